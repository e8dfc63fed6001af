"""Terminal output shared by the commands: rich progress on a TTY, plain lines otherwise.

Long runs must show progress to a person and stay grep-able in CI logs, so every command
goes through these two helpers instead of printing on its own.
"""
from __future__ import annotations

import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any, Callable


def is_tty(stream: Any = None) -> bool:
    stream = stream or sys.stderr
    return bool(getattr(stream, "isatty", lambda: False)())


@contextmanager
def progress_reporter(label: str, *, quiet: bool = False) -> Iterator[Callable[[float, float, int, int], None]]:
    """Yield ``update(done, total, passed, n)``: a rich bar on a TTY, a line every ~5 s otherwise."""
    if quiet:
        yield lambda *_: None
        return
    if is_tty():
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        with Progress(TextColumn("[bold]{task.description}"), BarColumn(), TextColumn("{task.fields[info]}"),
                      TimeElapsedColumn(), transient=True) as bar:
            task = bar.add_task(label, total=1.0, info="")

            def update(done: float, total: float, passed: int, n: int) -> None:
                bar.update(task, completed=done / total if total else 1.0,
                           info=f"t={done:6.1f}/{total:.0f} s  through {passed}/{n}")

            yield update
        return
    last = [0.0]

    def update_plain(done: float, total: float, passed: int, n: int) -> None:
        now = time.monotonic()
        if now - last[0] >= 5.0:
            last[0] = now
            print(f"{label}: t={done:.1f}/{total:.0f} s, through {passed}/{n}", file=sys.stderr, flush=True)

    yield update_plain


def summary_lines(metrics: dict[str, Any]) -> list[str]:
    """The one-screen summary printed after sim and fly."""
    ok = "SUCCESS" if metrics.get("success") else "FAILED"
    passage = metrics.get("passage_time_s")
    per_hole = ", ".join(f"{k}: {v}" for k, v in (metrics.get("per_hole") or {}).items())
    mp = metrics.get("min_pair_distance_m")
    lines = [
        f"{metrics.get('mission', '?')} [{metrics.get('algo', 'dgf')}] {ok}: "
        f"{metrics.get('passed')}/{metrics.get('n')} through"
        + (f" in {passage:.1f} s" if passage is not None else ""),
        f"  per hole: {per_hole or '-'}   in target region: {metrics.get('in_target', '-')}",
        f"  min pair distance (after 10 s): {mp if mp is not None else '-'} m   collisions: "
        f"{metrics.get('collisions')}   wall crashes: {metrics.get('wall_crashes')}   "
        f"max hole occupancy: {metrics.get('max_hole_occupancy')}"
        + (f"   wall clearance: {wc} m" if (wc := metrics.get("min_wall_clearance_m")) is not None else ""),
        f"  simulated {metrics.get('sim_time_s')} s in {metrics.get('steps')} steps, "
        f"wall time {metrics.get('wall_time_s')} s",
    ]
    vehicle = metrics.get("vehicle")
    if isinstance(vehicle, dict):
        lines.append(
            f"  vehicles: {vehicle.get('response')} response, {vehicle.get('predictor')} predictor, telemetry "
            f"{1000 * (vehicle.get('telemetry_age_s') or 0):.0f} ms old, loss {vehicle.get('loss')}"
        )
    loop = metrics.get("loop")
    if isinstance(loop, dict):
        lines.append(
            f"  loop: {loop.get('rate_hz')} Hz, {loop.get('cycles')} cycles, {loop.get('overruns')} overruns, "
            f"p50 {loop.get('p50_ms')} ms, p99 {loop.get('p99_ms')} ms"
        )
    return lines
