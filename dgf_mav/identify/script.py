"""The standard excitation script: which velocity setpoints to send, when, for identification.

Why this shape: a velocity response is told apart by long steps (15 s or more, so a
steady-state shortfall cannot pass for a slow integrator), at two amplitudes (to see
acceleration limits, which a linear model cannot mimic at both), sent both as a bare step and
as an open-loop ramp with acceleration feed-forward (``v_sp`` rising by ``a·dt`` per period,
``a`` in the acceleration fields), and as ``fly`` itself sends it: *follow* segments, where
``v_sp`` is the measured velocity plus ``a·dt`` with ``a`` as feed-forward, so the vehicle's
acceleration comes from what it makes of that pair. The last is not a detail: on real PX4 SIH
the open-loop ramps alone fit a feed-forward gain of 1.14, the whole script with follow
segments 0.77, and guidance built on 1.14 left passers crawling at 0.7 m/s for 25 s with
0.55 m/s² asked (docs/response-model.md). Each segment is followed by a stop long enough for
a slow tail to show. Every step is paired with its reverse so the vehicle ends where it
started, and a climb and descent close the script. Times are seconds from the start of the
script.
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
    feed-forward; 0 is a bare step with zero acceleration fields. ``follow``: the ramp's
    ``v_sp`` is the measured velocity plus ``ramp·dt`` (``fly``'s law) instead of a clock.
    """

    start: float
    duration: float
    axis: str
    speed: float
    ramp: float = 0.0
    label: str = ""
    follow: bool = False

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

    def setpoint(self, t: float, v_prev: np.ndarray, v_meas: np.ndarray | None = None,
                 dt: float = 0.05) -> tuple[np.ndarray, np.ndarray, int]:
        """``(v_sp, a_ff, segment)`` at ``t``: NED velocity and acceleration feed-forward.

        ``v_prev`` is the velocity setpoint sent one period ago (ramps continue from it);
        ``v_meas`` the newest measured velocity and ``dt`` the period, for follow segments
        (without ``v_meas`` they run as open-loop ramps)."""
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
        if seg.follow and v_meas is not None:
            now = float(v_meas[ax])
            sign = np.sign(seg.speed - now)
            if abs(seg.speed - now) > seg.ramp * dt:  # fly's law until the speed is reached
                v[ax] = now + sign * seg.ramp * dt
                a[ax] = sign * seg.ramp
            else:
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


def _build(blocks: Sequence[tuple[str, float, float] | tuple[str, float, float, bool]], step_s: float,
           stop_s: float, hover_s: float, climb: float | None) -> Script:
    segs: list[Segment] = []
    t = hover_s
    for axis, speed, ramp, *rest in blocks:
        follow = bool(rest and rest[0])
        kind = "follow" if follow else ("ff" if ramp > 0 else "step")
        for sign in (1.0, -1.0):
            segs.append(Segment(t, step_s, axis, sign * speed, ramp, f"{axis} {sign * speed:+g} {kind}", follow))
            t += step_s
            segs.append(Segment(t, stop_s, axis, 0.0, ramp, f"{axis} stop {kind}", follow))
            t += stop_s
    if climb:
        for sign, what in ((-1.0, "climb"), (1.0, "descend")):
            segs.append(Segment(t, 4.0, "down", sign * climb, 0.0, f"{what} {climb:g}"))
            t += 4.0
            segs.append(Segment(t, 6.0, "down", 0.0, 0.0, f"{what} stop"))
            t += 6.0
    return Script(tuple(segs), hover_s)


def standard_script(amplitudes: Sequence[float] = (1.0, 2.0), *, step_s: float = 15.0, stop_s: float = 10.0,
                    ramp: float = 2.0, follow: float = 1.0, hover_s: float = 5.0, climb: float = 1.0) -> Script:
    """Both horizontal axes, each amplitude, bare step and feed-forward ramp, then per axis
    the largest amplitude as ``fly`` sends it (``follow`` m/s², 0 = none), then a climb."""
    blocks: list = [(axis, amp, r) for axis in ("north", "east") for amp in amplitudes for r in (0.0, ramp)]
    if follow > 0 and amplitudes:
        blocks += [(axis, max(amplitudes), follow, True) for axis in ("north", "east")]
    return _build(blocks, step_s, stop_s, hover_s, climb)


def short_script(speed: float = 2.0, *, step_s: float = 15.0, stop_s: float = 10.0, hover_s: float = 3.0) -> Script:
    """The 2 m/s bare steps along north only: what the mock-vs-autopilot comparison flies."""
    return _build([("north", speed, 0.0)], step_s, stop_s, hover_s, None)
