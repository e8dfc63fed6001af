"""The overload rule: a control loop that keeps missing its periods stops the flight safely.

A ground station short of CPU (too many vehicles at too high a ``--time-scale`` for its cores,
a busy machine) does not stall: it runs, late. Each cycle then computes on older telemetry,
its setpoints leave late, lost periods are skipped, and the swarm, which the game and the
flocking keep a few metres apart, flies on commands meant for where it was. N=28 on the mock
at ``--time-scale 4`` on two cores shared with other work overran 30-45 % of its periods and
ended with 15-60 collisions and most of the swarm in the wall. Holding (each autopilot keeps
its own position, no ground loop needed) turns that into a stop with a reason.

Judged over a window of mission time, only while setpoints stream: the climb and the DGF
phase. One slow cycle (a garbage collection, a burst of events) is not an overload; most of
a second of them is.
"""
from __future__ import annotations

import collections
from collections.abc import Callable

__all__ = ["OverloadWatch"]


class OverloadWatch:
    """``on_overload(ratio)`` once, when more than ``max_ratio`` of the last ``window`` periods
    overran (a skipped period counts as an overrun)."""

    def __init__(self, window: int, on_overload: Callable[[float], None], *, max_ratio: float = 0.6) -> None:
        self.window = max(4, window)
        self.max_ratio = max_ratio
        self._on_overload = on_overload
        self._recent: collections.deque[bool] = collections.deque(maxlen=self.window)
        self._overruns = 0
        self.tripped = False
        self.worst_ratio = 0.0

    def period(self, overran: bool, skipped: int = 0, *, judged: bool = True) -> None:
        """One cycle's verdict (and the periods lost before it); ``judged`` False outside the
        streaming phases, where the window starts afresh."""
        if not judged:
            self._recent.clear()
            self._overruns = 0
            return
        for late in [True] * min(skipped, self.window) + [overran]:
            if len(self._recent) == self.window:
                self._overruns -= self._recent[0]
            self._recent.append(late)
            self._overruns += late
        if len(self._recent) < self.window:
            return
        ratio = self._overruns / self.window
        self.worst_ratio = max(self.worst_ratio, ratio)
        if ratio > self.max_ratio and not self.tripped:
            self.tripped = True
            self._on_overload(ratio)
