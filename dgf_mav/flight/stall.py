"""The fail-closed stall rule: a control loop that has not run for too long never sends again.

Measured as the wall time between two cycles (and between two ticks of the supervisor's
watchdog, which notices a blocked event loop even if the control loop is the task that is
held up). Not as a cycle's lateness against its deadline: the scheduler skips lost periods, so
lateness only ever shows a cycle's own run time, and a process suspended for ten seconds would
look on time.

The limit is the vehicles' own: the shortest offboard-loss timeout the backstop audit read
(or ``stall_limit_s`` if given). Why a stall ends the flight instead of resuming: after that
long the vehicles are on their own offboard-loss failsafe (PX4 ``COM_OF_LOSS_T``, ArduCopter ``GUID_TIMEOUT``; the
backstop audit checks they are set). A stream that starts again would pull each vehicle back
into OFFBOARD from wherever its failsafe left it, inside a game that went on without it.
"""
from __future__ import annotations

import time
from collections.abc import Callable

__all__ = ["StallWatch"]


class StallWatch:
    """``limit_wall_s``: the longest gap between cycles, wall seconds; ``on_stall(gap)`` once.
    Only judged while ``streaming()`` says setpoints are going out (before and after that,
    nobody depends on the stream)."""

    def __init__(self, limit_wall_s: float, on_stall: Callable[[float], None],
                 streaming: Callable[[], bool]) -> None:
        self.limit = limit_wall_s
        self._on_stall = on_stall
        self._streaming = streaming
        self._last: float | None = None
        self.stalled = False
        self.worst_gap_s = 0.0

    def reset(self) -> None:
        self._last = time.monotonic()

    def check(self) -> None:
        """Start of a cycle: did the previous one start too long ago? Start to start, not end to
        start: a process suspended in the middle of a cycle (SIGSTOP, a VM pause) ends that cycle
        late, and an end-to-start gap would then look short while the next cycle judged every
        vehicle stale on the suspension's age, never calling it a stall."""
        now = time.monotonic()
        if self._last is None:
            return
        gap = now - self._last
        self._last = now
        self.worst_gap_s = max(self.worst_gap_s, gap)
        self.check_gap(gap)

    def watchdog(self, gap_s: float) -> float | None:
        """The supervisor's watchdog tick, ``gap_s`` after its last one. A long gap of its own
        means the whole event loop was held: a stall. An on-time watchdog while the loop has
        not cycled for longer than the limit means the loop task itself is stuck: returned
        (seconds since its last cycle) for the caller to treat as the bug it is."""
        if self._last is None or self.stalled or not self._streaming():
            return None
        if gap_s > self.limit:
            self.check_gap(gap_s)
            return None
        since = time.monotonic() - self._last
        return since if since > self.limit else None

    def check_gap(self, gap_s: float) -> None:
        """Also called by the watchdog with its own tick gap (the event loop was blocked)."""
        if gap_s > self.limit and not self.stalled and self._last is not None and self._streaming():
            self.stalled = True
            self._on_stall(gap_s)
