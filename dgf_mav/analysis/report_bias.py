"""A vehicle's reported velocity against the rate of its own reported position.

Why: PX4 SIH's estimator reports a velocity its position does not follow (0.13-0.29 m/s std,
~3.5 s), and the autopilot flies that report, so the vehicle drifts while its velocity reads
steady. This is the measure benchmarks/crossings.py prints from a flight's tlog and the mock's
model of that bias is held to.
"""
from __future__ import annotations

import numpy as np

__all__ = ["report_bias"]


def report_bias(t: np.ndarray, pos: np.ndarray, vel: np.ndarray, window: float = 1.0,
                step: float = 0.1) -> np.ndarray:
    """``(samples, axes)`` mean reported velocity minus position change over ``window`` seconds,
    every ``step`` s; ``t`` the vehicle's own sample times (sorted, distinct), ``pos`` and ``vel``
    ``(samples, axes)``."""
    grid = np.arange(t[0] + window, t[-1] - window, step)
    lo, hi = grid - window / 2, grid + window / 2
    out = np.empty((len(grid), pos.shape[1]))
    for k in range(pos.shape[1]):
        moved = np.interp(hi, t, pos[:, k]) - np.interp(lo, t, pos[:, k])
        area = np.concatenate([[0.0], np.cumsum(np.diff(t) * 0.5 * (vel[1:, k] + vel[:-1, k]))])
        out[:, k] = (np.interp(hi, t, area) - np.interp(lo, t, area) - moved) / window
    return out
