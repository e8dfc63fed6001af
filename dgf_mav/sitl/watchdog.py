"""Watchdog process: stops a launcher's SITL instances when the launcher dies, even by ``kill -9``.

``PR_SET_PDEATHSIG`` is the kernel's way to do this, but it is not delivered on every kernel
(it was not on the virtual machine this was built on), and neither autopilot can be changed
to watch us. So the launcher starts this small process with a pipe on its stdin and keeps the
write end; it writes ``+PGID`` for every instance it starts and ``-PGID`` for every one it
stops itself. When the pipe reaches end-of-file without a final ``exit`` line, the launcher
is gone (the kernel closes a dead process's files whatever killed it), and the watchdog
stops every group still listed: SIGTERM, then SIGKILL after a grace period. Groups are only
ever the ones the launcher named, never processes found by name.

Run as ``python -m dgf_mav.sitl.watchdog``; it imports nothing beyond the standard library
so it is up before the first instance starts.
"""
from __future__ import annotations

import os
import signal
import sys
import time

__all__ = ["main", "stop_groups"]

GRACE_S = 5.0


def _alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def stop_groups(groups: set[int], grace: float = GRACE_S) -> None:
    for pgid in groups:
        try:
            os.killpg(pgid, signal.SIGTERM)
        except (ProcessLookupError, PermissionError):
            pass
    deadline = time.monotonic() + grace
    while time.monotonic() < deadline and any(_alive(g) for g in groups):
        time.sleep(0.1)
    for pgid in groups:
        try:
            os.killpg(pgid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass


def main() -> int:
    for sig in (signal.SIGINT, signal.SIGHUP, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)  # only the pipe decides; the launcher's Ctrl-C is not ours
    groups: set[int] = set()
    for raw in sys.stdin.buffer:
        line = raw.strip().decode(errors="replace")
        if line == "exit":
            return 0
        try:
            if line.startswith("+"):
                groups.add(int(line[1:]))
            elif line.startswith("-"):
                groups.discard(int(line[1:]))
        except ValueError:
            continue
    if groups:
        stop_groups(groups)
    return 0


if __name__ == "__main__":
    sys.exit(main())
