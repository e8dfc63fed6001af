"""Step-response figures of a record: time to 63 % and 90 %, speed reached, stop time.

These are the numbers people compare vehicles by (and the acceptance figures of the mock
against a real autopilot), taken per bare velocity step of the script along its axis: the
step starts when its setpoint is first sent, "speed reached" is the mean over the last third
of the step, the stop time is from the stop setpoint until speed stays below 0.2 m/s.

``source`` picks the velocity judged: the telemetry's estimate (what the vehicle reports and
the controller flies on), the simulator's truth, or ``best`` (truth where the record has it).
On PX4 SIH the two differ where it matters most: its stop ends in a slow tail that crosses
0.2 m/s at about 0.03 m/s per second, and its estimate is off by 0.13-0.29 m/s for seconds,
so the stop time read on the estimate moved between 6.3 and 9.2 s over four real runs.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dgf_mav.identify.record import IdRecord
from dgf_mav.identify.script import AXES

__all__ = ["STOP_SPEED", "StepFigures", "mean_step_figures", "step_figures", "summarise"]

STOP_SPEED = 0.2  # m/s


@dataclass(frozen=True)
class StepFigures:
    label: str
    speed_sp: float
    t63: float | None
    t90: float | None
    reached: float
    stop: float | None


def _first_after(t: np.ndarray, mask: np.ndarray, t0: float) -> float | None:
    hit = np.nonzero(mask)[0]
    return float(t[hit[0]] - t0) if len(hit) else None


def _bare_steps(rec: IdRecord, speed: float | None):
    """(label, axis, target speed, start, stop start, stop end) of each bare horizontal step
    that has its stop segment after it (only those of ``abs(speed)`` if given)."""
    seg = rec.sp[:, 7].astype(int)
    for k, label in enumerate(rec.labels):
        parts = label.split()
        if len(parts) != 3 or parts[2] != "step" or parts[0] not in ("north", "east") or parts[1] == "stop":
            continue
        rows, stop_rows = np.nonzero(seg == k)[0], np.nonzero(seg == k + 1)[0]
        if len(rows) == 0 or len(stop_rows) == 0:
            continue
        ax = AXES[parts[0]]
        target = float(rec.sp[rows[0], 1 + ax])
        if speed is not None and abs(abs(target) - speed) > 1e-6:
            continue
        yield label, ax, target, rec.sp[rows[0], 0], rec.sp[stop_rows[0], 0], rec.sp[stop_rows[-1], 0]


def step_figures(rec: IdRecord, speed: float | None = None, source: str = "estimate") -> list[StepFigures]:
    """Figures for every bare horizontal step (optionally only those of ``abs(speed)``)."""
    out: list[StepFigures] = []
    tm, vm = rec.velocity(source)
    for label, ax, target, t0, t_stop, t_end in _bare_steps(rec, speed):
        sign = np.sign(target)
        during = (tm >= t0) & (tm < t_stop)
        along = vm[:, ax] * sign
        v_t, v_a = tm[during], along[during]
        if len(v_t) < 5:
            continue
        tail = v_t >= t0 + (t_stop - t0) * 2 / 3
        reached = float(np.mean(v_a[tail]))
        t63 = _first_after(v_t, v_a >= 0.63 * abs(target), t0)
        t90 = _first_after(v_t, v_a >= 0.90 * abs(target), t0)
        after = (tm >= t_stop) & (tm <= t_end)
        s_t = tm[after]
        speed_h = np.hypot(vm[after, 0], vm[after, 1])
        above = np.nonzero(speed_h >= STOP_SPEED)[0]
        if len(s_t) == 0:
            stop = None
        elif len(above) == 0:
            stop = 0.0
        elif above[-1] + 1 < len(s_t):
            stop = float(s_t[above[-1] + 1] - t_stop)
        else:
            stop = None  # still moving at the end of the stop segment
        out.append(StepFigures(label, target, t63, t90, reached, stop))
    return out


def summarise(figs: list[StepFigures]) -> dict[str, float | None]:
    """Means over steps (a figure missing on any step, e.g. PX4 never reaching 90 %, is None)."""
    def mean(values: list[float | None]) -> float | None:
        if not values or any(v is None for v in values):
            return None
        return round(float(np.mean(values)), 3)

    return {
        "t63_s": mean([f.t63 for f in figs]),
        "t90_s": mean([f.t90 for f in figs]),
        "reached_ms": mean([f.reached for f in figs]),
        "stop_s": mean([f.stop for f in figs]),
        "steps": len(figs),
    }


def mean_step_figures(recs: list[IdRecord], speed: float = 2.0, source: str = "estimate",
                      dt: float = 0.05) -> dict[str, float | None]:
    """The figures of the mean step: every bare step of ``speed`` m/s of every record, turned
    onto its own axis (along, across), averaged on one time grid, and measured once.

    Why not the mean of each step's figures: a stop time is where a slow tail crosses
    0.2 m/s, and one vehicle's estimator noise moves that crossing by seconds (on PX4 SIH one
    vehicle's stop read 5.8 s to never in one run); averaged first, the noise mostly cancels
    and the figure is the autopilot's. Needs records whose noise is independent (real vehicles,
    or SITL clones flown with ``identify --stagger``)."""
    traces, step_s = [], None
    for rec in recs:
        tm, vm = rec.velocity(source)
        if len(tm) < 5:
            continue
        for _label, ax, target, t0, t_stop, t_end in _bare_steps(rec, speed):
            if step_s is None:
                step_s, length = t_stop - t0, t_end - t0
                grid = np.arange(0.0, length, dt)
            along = np.interp(t0 + grid, tm, vm[:, ax]) * np.sign(target)
            across = np.interp(t0 + grid, tm, vm[:, 1 - ax])
            traces.append(np.column_stack([along, across]))
    if not traces:
        return {"t63_s": None, "t90_s": None, "reached_ms": None, "stop_s": None, "steps": 0}
    mean = np.mean(traces, axis=0)
    during = grid < step_s
    along = mean[:, 0]

    def rise(level: float) -> float | None:
        """When the mean trace first reaches ``level``, interpolated between grid points (the
        0.05 s grid alone is 5 % of a one-second rise)."""
        hit = np.nonzero(during & (along >= level))[0]
        if not len(hit):
            return None
        k = int(hit[0])
        if k == 0:
            return 0.0
        frac = (level - along[k - 1]) / max(along[k] - along[k - 1], 1e-9)
        return round(float(grid[k - 1] + frac * dt), 3)

    horizontal = np.hypot(mean[:, 0], mean[:, 1])
    fast = np.nonzero(~during & (horizontal >= STOP_SPEED))[0]
    if len(fast) and fast[-1] == len(grid) - 1:
        stop = None
    elif len(fast):
        k = int(fast[-1])  # the last sample at or above: it crosses below before the next
        frac = (horizontal[k] - STOP_SPEED) / max(horizontal[k] - horizontal[k + 1], 1e-9)
        stop = round(float(grid[k] + frac * dt - step_s), 3)
    else:
        stop = 0.0
    return {"t63_s": rise(0.63 * speed), "t90_s": rise(0.9 * speed),
            "reached_ms": round(float(along[during & (grid >= step_s * 2 / 3)].mean()), 3), "stop_s": stop,
            "steps": len(traces)}
