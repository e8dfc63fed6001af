"""The overload warning: a control loop that keeps missing its periods says so, once.

A ground station short of CPU (too many vehicles at too high a ``--time-scale`` for its cores,
a busy machine) does not stall: it runs, late. Each cycle then computes on older telemetry and
its setpoints leave late. The operator should hear of it, with the fix: a lower
``--time-scale`` or a smaller swarm.

Why a warning and not a safe stop: a stop was tried. With half a core taken by another process
it turned a 4x N=28 mock flight that crashed 12-18 pairs into a clean hold at 36.8 s, but in a
full CI run flights that went on to succeed overran 61-70 % of their periods just the same
(the SITL tier at 1x and 2x, the mock at 4x), and the stop failed six of them. The overrun
ratio does not tell a loaded-but-safe flight from a wreck in the making, so it only warns.

Judged over a window of mission time, only while setpoints stream (the climb and the DGF
phase): one slow cycle is not an overload; most of the window is.
"""
from __future__ import annotations

import collections
from collections.abc import Callable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from dgf_mav.flight.flight import Flight

__all__ = ["OverloadWatch", "on_overload"]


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


def on_overload(f: "Flight", ratio: float) -> None:
    """The flight's warning: most recent control periods overran, so the loop flies on late data."""
    f.event("overload", overrun_ratio=round(ratio, 3), window_s=round(f.overload.window * f.mission.control.dt, 3),
            time_scale=f.opt.time_scale, phase=f.phase,
            hint="the ground station cannot keep this control rate: lower --time-scale or the swarm size")
