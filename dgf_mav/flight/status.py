"""What the operator sees: a live status line on a terminal, plain log lines otherwise.

On a TTY a rich ``Live`` line is redrawn a few times a second (vehicles ready, motion-state
counts, passed per hole, loop health) with log lines scrolling above it. Piped into a file or
CI log, the same information comes as one plain line every few seconds, so logs stay short
and greppable. ``--quiet`` keeps only warnings.
"""
from __future__ import annotations

import sys
import time
from typing import Any, TextIO

from dgf_mav.flight.snapshot import STATE_LABELS



def format_status(s: dict[str, Any]) -> str:
    parts = [f"{s.get('phase', '?'):<8}"]
    if "t" in s:
        parts.append(f"t={s['t']:6.1f}s")
    if "ready" in s:
        parts.append(f"ready {s['ready']}/{s['n']}")
    counts = s.get("states")
    if counts:
        parts.append(" ".join(f"{name}:{counts.get(name, 0)}" for name in STATE_LABELS if counts.get(name)))
    if s.get("per_hole") is not None:
        holes = " ".join(f"{k}:{v}" for k, v in s["per_hole"].items())
        parts.append(f"passed {s.get('passed', 0)}/{s['n']} ({holes})")
    if s.get("excluded"):
        parts.append(f"excluded {s['excluded']}")
    loop = s.get("loop")
    if loop:
        parts.append(f"loop {loop.get('rate_hz', 0):.0f}Hz p99 {loop.get('p99_ms') or 0:.1f}ms over {loop.get('overruns', 0)}"
                     f" age {loop.get('age_ms') or 0:.0f}ms")
    return " | ".join(parts)


class StatusView:
    def __init__(self, *, quiet: bool = False, stream: TextIO | None = None, tty: bool | None = None,
                 plain_every_s: float = 5.0) -> None:
        self.stream = stream or sys.stderr
        self.quiet = quiet
        self.tty = self.stream.isatty() if tty is None else tty
        self.plain_every_s = plain_every_s
        self._next_plain = 0.0
        self._live = None
        if self.tty and not quiet:
            from rich.console import Console
            from rich.live import Live
            from rich.text import Text

            self._text = Text
            self._console = Console(file=self.stream)
            self._live = Live(Text(""), console=self._console, refresh_per_second=4, transient=False)
            self._live.start()

    def log(self, line: str, *, warning: bool = False) -> None:
        if self.quiet and not warning:
            return
        if self._live is not None:
            self._console.print(("[yellow]" if warning else "") + line, markup=warning, highlight=False)
        else:
            print(line, file=self.stream, flush=True)

    def update(self, status: dict[str, Any]) -> None:
        if self.quiet:
            return
        line = format_status(status)
        if self._live is not None:
            self._live.update(self._text(line))
            return
        now = time.monotonic()
        if now >= self._next_plain:
            self._next_plain = now + self.plain_every_s
            print(line, file=self.stream, flush=True)

    def close(self) -> None:
        if self._live is not None:
            self._live.stop()
            self._live = None
