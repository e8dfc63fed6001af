"""Fit the response model to a record: bounded least squares on measured velocity.

Why simulate the whole script open-loop rather than fit each step: the slow mode and the
feed-forward gain only show across steps (a tail carried into the next step, a ramp's lead),
and a velocity model is stable, so replaying all setpoints from the first measured velocity
does not drift. The residual is measured minus modelled velocity at every telemetry sample;
the fit starts from several initial guesses (a local optimiser on a model with a dead time
and a rate limit has local minima) and keeps the best.
"""
from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np
from scipy.optimize import least_squares

from dgf_mav.identify.model import PARAM_BOUNDS, ResponseParams, simulate
from dgf_mav.identify.record import IdRecord

__all__ = ["FitResult", "fit_record", "fit_records", "model_error", "replay"]

DT = 0.02  # s, simulation step of the fit
FREE = ("delay", "shaping_tau", "fast_tau", "fast_gain", "slow_tau", "slow_gain", "ff_gain", "accel_max",
        "z_tau", "z_gain")
# The loop model: its D gain is held at the start's (with the drag and the thrust lag it is
# nearly unidentifiable from velocity alone; PX4's MPC_XY_VEL_D_ACC is known), and accel_max too
# (the script never reaches a tilt limit).
FREE_LOOP = ("delay", "ff_gain", "loop_p", "loop_i", "drag", "thrust_tau", "z_tau", "z_gain")
MODELS = ("modes", "loop")
# PX4's velocity-loop defaults (MPC_XY_VEL_P/I/D_ACC 1.8/0.4/0.2) on SIH's drag (SIH_KDV/SIH_MASS 1/s).
LOOP_START = ResponseParams(delay=0.05, ff_gain=1.0, accel_max=5.0, loop_p=1.8, loop_i=0.4, loop_d=0.2, drag=1.0,
                            thrust_tau=0.1, z_tau=0.1)


@dataclass(frozen=True)
class FitResult:
    params: ResponseParams
    rms: float  # m/s, horizontal, whole script
    rms_steps2: float | None  # m/s, horizontal, over the 2 m/s steps and their stops
    rms_vertical: float  # m/s
    samples: int


def replay(rec: IdRecord, p: ResponseParams) -> tuple[np.ndarray, np.ndarray]:
    """(measurement times, modelled velocity at them) over the script part of the record."""
    scripted = rec.sp[rec.sp[:, 7] >= 0]
    t0, t1 = scripted[0, 0], scripted[-1, 0]
    # Start a second early (in the hover) so the first step also goes through the delay line.
    start = max(float(rec.sp[0, 0]), t0 - 1.0)
    grid = np.arange(start, t1, DT)
    v_sp, a_ff = rec.setpoint_at(grid)
    tm = rec.meas[:, 0]
    inside = (tm >= t0 + DT) & (tm < t1 - DT)
    j0 = int(np.argmin(np.abs(tm - start)))
    v_model = simulate(p, grid, v_sp, a_ff, v0=rec.meas[j0, 4:7])
    at = np.column_stack([np.interp(tm[inside], grid, v_model[:, c]) for c in range(3)])
    return np.nonzero(inside)[0], at


def model_error(rec: IdRecord, p: ResponseParams, *, segments: set[int] | None = None) -> tuple[float, float]:
    """RMS (horizontal, vertical) of measured minus modelled velocity, optionally on some segments."""
    idx, v_model = replay(rec, p)
    err = rec.meas[idx, 4:7] - v_model
    if segments is not None:
        seg = _segment_of_samples(rec, rec.meas[idx, 0])
        keep = np.isin(seg, list(segments))
        err = err[keep]
    if len(err) == 0:
        return float("nan"), float("nan")
    return float(np.sqrt(np.mean(np.sum(err[:, :2] ** 2, axis=1)))), float(np.sqrt(np.mean(err[:, 2] ** 2)))


def _segment_of_samples(rec: IdRecord, t: np.ndarray) -> np.ndarray:
    idx = np.searchsorted(rec.sp[:, 0], t, side="right") - 1
    return rec.sp[np.maximum(idx, 0), 7].astype(int)


def steps_of(rec: IdRecord, speed: float) -> set[int]:
    """Segment indices of the bare steps of ``speed`` m/s and the stops after them."""
    out: set[int] = set()
    for k, label in enumerate(rec.labels):
        parts = label.split()
        if len(parts) == 3 and parts[2] == "step" and parts[1] != "stop" and abs(abs(float(parts[1])) - speed) < 1e-6:
            out |= {k, k + 1}
    return out


def fit_record(rec: IdRecord, *, start: ResponseParams | None = None, model: str = "modes") -> FitResult:
    """The best-fitting parameters of the model for ``rec``."""
    return fit_records([rec], start=start, model=model)


def fit_records(recs: list[IdRecord], *, start: ResponseParams | None = None, model: str = "modes") -> FitResult:
    """One set of parameters fitted to several records at once (the figures are over all).

    Why jointly: vehicles of one airframe and firmware share a response, and each record
    carries its own estimator noise; one fit over all of them averages the noise out instead
    of fitting it (on PX4 SIH one vehicle's stop tail was 20 % slower than three averaged)."""
    for rec in recs:
        if len(rec.meas) < 100 or len(rec.sp) < 50 or not (rec.sp[:, 7] >= 0).any():
            raise ValueError("record too short to fit (needs the script's setpoints and telemetry)")
    if not recs:
        raise ValueError("no record to fit")
    if model not in MODELS:
        raise ValueError(f"unknown model {model!r} (one of: {', '.join(MODELS)})")
    measured = [rec.meas[replay(rec, ResponseParams())[0], 4:7] for rec in recs]
    free = FREE_LOOP if model == "loop" else FREE
    lo = np.array([PARAM_BOUNDS[k][0] for k in free])
    hi = np.array([PARAM_BOUNDS[k][1] for k in free])
    base = (start if start is not None and start.is_loop else LOOP_START) if model == "loop" else ResponseParams()
    if model == "loop":
        lo[free.index("loop_p")] = 0.05  # 0 would switch the structure

    def params_of(x: np.ndarray) -> ResponseParams:
        return replace(base, **dict(zip(free, (float(v) for v in x))))

    def residual(x: np.ndarray) -> np.ndarray:
        p = params_of(x)
        parts = []
        for rec, meas in zip(recs, measured):
            err = meas - replay(rec, p)[1]
            parts += [err[:, 0], err[:, 1], 0.5 * err[:, 2]]
        return np.concatenate(parts)

    if model == "loop":
        guesses = [base, replace(base, loop_p=3.0, loop_i=1.0, drag=0.3, thrust_tau=0.2)]
    else:
        guesses = [start or ResponseParams(),
                   ResponseParams(delay=0.1, fast_tau=0.5, fast_gain=0.85, slow_tau=5.0, slow_gain=0.1, ff_gain=0.5,
                                  accel_max=4.0),
                   ResponseParams(delay=0.1, shaping_tau=0.3, fast_tau=0.3, fast_gain=1.0, slow_gain=0.0, accel_max=2.5)]
    best = None
    for g in guesses:
        x0 = np.clip([getattr(g, k) for k in free], lo + 1e-6, hi - 1e-6)
        sol = least_squares(residual, x0, bounds=(lo, hi), x_scale="jac", diff_step=1e-3, max_nfev=120)
        if best is None or sol.cost < best.cost:
            best = sol
    p = params_of(best.x)
    return FitResult(p, *_errors(recs, p), int(sum(len(m) for m in measured)))


def _errors(recs: list[IdRecord], p: ResponseParams) -> tuple[float, float | None, float]:
    """RMS (horizontal, over the 2 m/s steps, vertical) of ``p`` over all of ``recs``."""
    h, two, v = [], [], []
    for rec in recs:
        idx, v_model = replay(rec, p)
        err = rec.meas[idx, 4:7] - v_model
        h.append(np.sum(err[:, :2] ** 2, axis=1))
        v.append(err[:, 2] ** 2)
        if segs := steps_of(rec, 2.0):
            keep = np.isin(_segment_of_samples(rec, rec.meas[idx, 0]), list(segs))
            two.append(np.sum(err[keep, :2] ** 2, axis=1))
    rms2 = float(np.sqrt(np.mean(np.concatenate(two)))) if two and sum(map(len, two)) else None
    return float(np.sqrt(np.mean(np.concatenate(h)))), rms2, float(np.sqrt(np.mean(np.concatenate(v))))


def with_params(p: ResponseParams, **changes: float) -> ResponseParams:
    """``p`` with some parameters changed, each clipped to its bounds."""
    names = {f.name for f in fields(ResponseParams)}
    clipped = {k: float(np.clip(v, *PARAM_BOUNDS[k])) for k, v in changes.items() if k in names}
    return replace(p, **clipped)
