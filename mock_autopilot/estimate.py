"""Estimator error: the gap between where a vehicle says it is and where it really is.

Why the mock needs one: real PX4 SIH's EKF estimate was measured off the simulator's truth by
0.2 m (per horizontal axis, std) in position and 0.25 m/s in velocity, each correlated over
about 2.5 s, while claiming centimetres. The autopilot flies its *estimate*: the response
that ``dgf-mav identify`` measured is the estimate's, and the truth is the estimate minus the
error. So a swarm the controller keeps 4.4 m apart can be 3.8 m apart, and nothing on the
link shows it except the simulator's truth. A mock with exact estimates cannot show that, so
flights that passed on the mock failed on SITL. With an error model the mock's physics stays
the estimate (the ground sees what it saw before) and the truth it streams the way SIH does
(HIL_STATE_QUATERNION) drifts from it, for the flight's truth scoring.

A second, separate error: the *report bias*. Real PX4 SIH reports a velocity that its own
reported position does not follow (0.13-0.29 m/s std per axis, correlated over ~3.5 s), and
flies that report: its velocity loop makes the reported velocity follow the setpoint, so the
vehicle really moves at the setpoint minus the bias. The mock reproduces it with a
Gauss-Markov ``b`` (``report_bias_ms``, ``report_bias_s``): the physics' velocity loop aims at
the setpoint minus ``b`` and the velocity streams report the physics' velocity plus ``b``,
while positions are reported as before.

The model, per vehicle and horizontal axis: a velocity error ``e_v``, first-order
Gauss-Markov (std ``velocity_ms``, correlation ``correlation_s``), and a position error that
integrates it and is pulled back by the position fix, ``de_p/dt = e_v - e_p / tau_fix``, with
``tau_fix`` chosen so that ``e_p`` has std ``position_m``. The truth's velocity is then the
derivative of the truth's position, as it must be for a body that really moves.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["EstimateError", "EstimatorModel", "NONE", "PRESETS", "as_estimate_error", "gps_wander",
           "parse_estimate_error"]


@dataclass(frozen=True)
class EstimateError:
    position_m: float = 0.0  # std per horizontal axis
    velocity_ms: float = 0.0  # std per horizontal axis
    correlation_s: float = 2.5
    report_bias_ms: float = 0.0  # std per horizontal axis of reported minus flown velocity
    report_bias_s: float = 3.5

    @property
    def active(self) -> bool:
        return self.position_m > 0.0 or self.velocity_ms > 0.0 or self.report_bias_ms > 0.0


NONE = EstimateError()
# Measured on PX4 SIH (8 instances, 2 cores): estimate minus HIL_STATE_QUATERNION truth.
PRESETS = {"none": NONE, "px4_sih": EstimateError(0.2, 0.25, 2.5, 0.2)}


def parse_estimate_error(text: str) -> EstimateError:
    """``px4_sih``, ``none`` or ``POS_M,VEL_MS[,CORRELATION_S[,REPORT_BIAS_MS]]``; ValueError with a
    one-line reason."""
    if text in PRESETS:
        return PRESETS[text]
    parts = text.split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) not in (2, 3, 4) or not all(math.isfinite(v) for v in values):
        raise ValueError(f"estimate error {text!r}: give {', '.join(PRESETS)} or "
                         "POS_M,VEL_MS[,CORRELATION_S[,REPORT_BIAS_MS]]")
    err = EstimateError(*values)
    if not (0.0 <= err.position_m <= 10.0 and 0.0 <= err.velocity_ms <= 5.0 and 0.1 <= err.correlation_s <= 60.0
            and 0.0 <= err.report_bias_ms <= 2.0):
        raise ValueError(f"estimate error {text!r}: position 0-10 m, velocity 0-5 m/s, correlation 0.1-60 s, "
                         "report bias 0-2 m/s")
    return err


def as_estimate_error(spec: EstimateError | str | None) -> EstimateError:
    """What MockSwarm takes: a model, its text form (:func:`parse_estimate_error`) or None."""
    return parse_estimate_error(spec) if isinstance(spec, str) else spec or NONE


def gps_wander(noise: np.ndarray, sigma_m: float, dt: float, rng: np.random.Generator) -> None:
    """``--gps-noise``: a GPS-like random walk of the *reported* position (metres, pulled back
    towards zero, half as much vertically); unlike the error model the physics is the truth here."""
    noise += rng.normal(0.0, sigma_m * math.sqrt(dt), noise.shape) - noise * dt * 0.2
    noise[:, 2] *= 0.5


def _fix_tau(error: EstimateError) -> float:
    """``tau_fix`` giving ``e_p`` the std ``position_m``: var = sv^2 tf^2 tau / (tf + tau)."""
    sv, sp, tau = error.velocity_ms, error.position_m, error.correlation_s
    if sv <= 0.0 or sp <= 0.0:
        return 0.0
    lo, hi = 1e-4, 1e4
    for _ in range(100):  # var grows monotonically with tf: bisect
        mid = math.sqrt(lo * hi)
        if sv * sv * mid * mid * tau / (mid + tau) < sp * sp:
            lo = mid
        else:
            hi = mid
    return math.sqrt(lo * hi)


class EstimatorModel:
    """Per-vehicle estimate-minus-truth errors (NED, z always 0), advanced with the physics."""

    def __init__(self, n: int, error: EstimateError, rng: np.random.Generator, *,
                 report_bias: np.ndarray | None = None) -> None:
        self.error = error
        self.pos = np.zeros((n, 3))  # estimate minus truth, metres
        self.vel = np.zeros((n, 3))  # the driving velocity error e_v, m/s
        # reported minus flown velocity, m/s; updated in place (the physics' ``vel_bias``)
        self.report_bias = np.zeros((n, 3)) if report_bias is None else report_bias
        self.tau_fix = _fix_tau(error)
        self._rng = rng

    @property
    def active(self) -> bool:
        return self.error.active

    def velocity_offset(self, i: int) -> np.ndarray:
        """Estimate minus truth of vehicle ``i``'s velocity: d(e_p)/dt."""
        if self.tau_fix <= 0.0:
            return np.zeros(3)
        return self.vel[i] - self.pos[i] / self.tau_fix

    def step(self, dt: float) -> None:
        e = self.error
        phi = math.exp(-dt / e.correlation_s)
        if self.tau_fix > 0.0:
            self.pos[:, :2] += (self.vel[:, :2] - self.pos[:, :2] / self.tau_fix) * dt
        else:  # only one of the two given: each a plain Gauss-Markov process
            self._markov(self.pos, e.position_m, phi)
        self._markov(self.vel, e.velocity_ms, phi)
        if e.report_bias_ms > 0.0:
            self._markov(self.report_bias, e.report_bias_ms, math.exp(-dt / e.report_bias_s))

    def _markov(self, x: np.ndarray, sigma: float, phi: float) -> None:
        """One exact first-order Gauss-Markov step of the horizontal columns of ``x``."""
        if sigma <= 0.0:  # no such error: it stays at zero, and no draw is spent on it
            return
        x[:, :2] = phi * x[:, :2] + sigma * math.sqrt(1.0 - phi * phi) * self._rng.standard_normal((x.shape[0], 2))

    def reset(self, i: int) -> None:
        self.pos[i] = 0.0
        self.vel[i] = 0.0
        self.report_bias[i] = 0.0
