"""The standard excitation script: which velocity setpoints to send, when, for identification.

Why this shape: a velocity response is told apart by long steps (15 s or more, so a
steady-state shortfall cannot pass for a slow integrator), at two amplitudes (to see
acceleration limits, which a linear model cannot mimic at both), sent both as a bare step and
as the ramp-with-acceleration-feed-forward that ``fly`` sends (``v_sp`` rising by ``a·dt`` per
period with ``a`` in the acceleration fields), each followed by a stop long enough for a slow
tail to show. Every step is paired with its reverse so the vehicle ends where it started, and a
climb and descent close the script. Times are seconds from the start of the script.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["Segment", "Script", "standard_script", "short_script"]

AXES = {"north": 0, "east": 1, "down": 2}


@dataclass(frozen=True)
class Segment:
    """Hold velocity ``speed`` along ``axis`` from ``start`` for ``duration`` seconds.

    ``ramp`` > 0 approaches ``speed`` at that acceleration, with the acceleration sent as
    feed-forward (``fly``'s setpoint type); 0 is a bare step with zero acceleration fields.
    """

    start: float
    duration: float
    axis: str
    speed: float
    ramp: float = 0.0
    label: str = ""

    @property
    def end(self) -> float:
        return self.start + self.duration


@dataclass(frozen=True)
class Script:
    segments: tuple[Segment, ...]
    hover_s: float

    @property
    def duration(self) -> float:
        return self.segments[-1].end if self.segments else 0.0

    def segment_at(self, t: float) -> int:
        """Index of the segment running at ``t`` (-1 before the first, during the hover)."""
        for k, seg in enumerate(self.segments):
            if seg.start <= t < seg.end:
                return k
        return -1 if t < self.hover_s else len(self.segments) - 1

    def setpoint(self, t: float, v_prev: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """``(v_sp, a_ff, segment)`` at ``t``: NED velocity and acceleration feed-forward.

        ``v_prev`` is the velocity setpoint sent one period ago (ramps continue from it)."""
        k = self.segment_at(t)
        v = np.zeros(3)
        a = np.zeros(3)
        if k < 0:
            return v, a, k
        seg = self.segments[k]
        ax = AXES[seg.axis]
        if seg.ramp <= 0.0:
            v[ax] = seg.speed
            return v, a, k
        elapsed = t - seg.start
        # The ramp from where the previous segment left the setpoint, at the segment's acceleration.
        prev = self.segments[k - 1].speed if k > 0 and AXES[self.segments[k - 1].axis] == ax else 0.0
        gap = seg.speed - prev
        t_ramp = abs(gap) / seg.ramp
        if elapsed < t_ramp:
            sign = np.sign(gap)
            v[ax] = prev + sign * seg.ramp * elapsed
            a[ax] = sign * seg.ramp
        else:
            v[ax] = seg.speed
        return v, a, k


def _build(blocks: Sequence[tuple[str, float, float]], step_s: float, stop_s: float, hover_s: float,
           climb: float | None) -> Script:
    segs: list[Segment] = []
    t = hover_s
    for axis, speed, ramp in blocks:
        kind = "ff" if ramp > 0 else "step"
        for sign in (1.0, -1.0):
            segs.append(Segment(t, step_s, axis, sign * speed, ramp, f"{axis} {sign * speed:+g} {kind}"))
            t += step_s
            segs.append(Segment(t, stop_s, axis, 0.0, ramp, f"{axis} stop {kind}"))
            t += stop_s
    if climb:
        for sign, what in ((-1.0, "climb"), (1.0, "descend")):
            segs.append(Segment(t, 4.0, "down", sign * climb, 0.0, f"{what} {climb:g}"))
            t += 4.0
            segs.append(Segment(t, 6.0, "down", 0.0, 0.0, f"{what} stop"))
            t += 6.0
    return Script(tuple(segs), hover_s)


def standard_script(amplitudes: Sequence[float] = (1.0, 2.0), *, step_s: float = 15.0, stop_s: float = 10.0,
                    ramp: float = 2.0, hover_s: float = 5.0, climb: float = 1.0) -> Script:
    """Both horizontal axes, each amplitude, bare step and feed-forward ramp, then a climb."""
    blocks = [(axis, amp, r) for axis in ("north", "east") for amp in amplitudes for r in (0.0, ramp)]
    return _build(blocks, step_s, stop_s, hover_s, climb)


def short_script(speed: float = 2.0, *, step_s: float = 15.0, stop_s: float = 10.0, hover_s: float = 3.0) -> Script:
    """The 2 m/s bare steps along north only: what the mock-vs-autopilot comparison flies."""
    return _build([("north", speed, 0.0)], step_s, stop_s, hover_s, None)
