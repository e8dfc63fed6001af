"""From predicted states to setpoints: the one place that turns control laws into velocities.

The vehicle takes velocity setpoints with acceleration feed-forward, so DGF's acceleration
``u`` becomes ``v_sp = v_pred + u·dt`` (the *predicted measured* velocity plus one period of
``u``; integrating our own commanded velocity instead fails, docs/algorithm.md) and ``u`` itself is
the feed-forward. Real vehicles do not deliver that (PX4 SIH reaches 65 % of a step at once,
the rest over seconds; ArduCopter integrates the feed-forward itself), so when the predictor
carries the vehicle's identified response, ``v_sp`` is instead the model's inverse: the
setpoint whose modelled acceleration is ``u`` (bounded about the plain law). Limits:
``‖u‖ ≤ max_accel``, ``‖v_sp‖ ≤ max_speed`` horizontally; altitude is a P-loop on the
predicted height, bounded in both directions and by the safety envelope.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from dgf_mav.core.vectors import clamp_norm

__all__ = ["Guidance", "Limits", "ResponseInverse", "clamp_norm"]


class ResponseInverse(Protocol):
    def compensate(self, v_pred: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """Horizontal velocity setpoints under which the vehicle's acceleration is ``u``."""


@dataclass(frozen=True)
class Limits:
    dt: float
    max_speed: float
    max_accel: float
    altitude: float  # m above the mission origin
    min_altitude: float
    max_altitude: float
    kp_alt: float = 1.0
    climb_speed: float = 2.0
    descent_speed: float = 1.5
    kp_hold: float = 1.0
    ki_hold: float = 0.25  # critically damped with kp_hold on a vehicle that answers at once
    hold_trim_max: float = 1.0  # m/s: the integral's bound, well above any estimator bias measured
    hold_speed: float = 1.0


class Guidance:
    def __init__(self, limits: Limits, response: object | None = None) -> None:
        self.lim = limits
        # The predictor, when it models the vehicle's response (it has ``compensate``).
        self.response: ResponseInverse | None = response if hasattr(response, "compensate") else None

    def vertical(self, alt_pred: np.ndarray, target: float | None = None) -> np.ndarray:
        """NED vz (positive down) holding ``target`` altitude, bounded."""
        lim = self.lim
        target = lim.altitude if target is None else target
        target = min(max(target, lim.min_altitude), lim.max_altitude)
        climb = lim.kp_alt * (target - alt_pred)
        return -np.clip(climb, -lim.descent_speed, lim.climb_speed)

    def hold_xy(self, q_pred: np.ndarray, anchor: np.ndarray, trim: np.ndarray) -> np.ndarray:
        """Horizontal position hold (climb-out, pause): GPS wander must not drift vehicles into
        each other. ``trim`` is the hold's integral (:meth:`hold_trim`), without which a vehicle
        whose reported velocity is biased settles bias/kp off its anchor (PX4 SIH: 0.9 m during a
        climb-out at the former kp 0.5, a mock pair 1.6 m apart when the game started)."""
        return clamp_norm(self.lim.kp_hold * (anchor - q_pred) + trim, self.lim.hold_speed)

    def hold_trim(self, trim: np.ndarray, q_pred: np.ndarray, anchor: np.ndarray) -> np.ndarray:
        """One period of the hold's integral, bounded to ``hold_trim_max``."""
        lim = self.lim
        return clamp_norm(trim + lim.ki_hold * lim.dt * (anchor - q_pred), lim.hold_trim_max)

    def from_accel(self, v_pred: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Horizontal ``(v_sp, a_ff)`` from the core's accelerations."""
        lim = self.lim
        a = clamp_norm(np.asarray(u, dtype=float), lim.max_accel)
        if self.response is not None:
            return clamp_norm(self.response.compensate(v_pred, a, lim.dt), lim.max_speed), a
        return clamp_norm(v_pred + a * lim.dt, lim.max_speed), a
