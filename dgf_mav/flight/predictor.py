"""State prediction: where each vehicle will be when the setpoint we compute now takes effect.

Why this exists (docs/algorithm.md, "Over MAVLink"): the DGF α-lattice is a stiff, lightly damped
spring network. Fed telemetry that is 30-50 ms old plus the uplink delay, its forces act on
where the vehicles *were*, the loop gains phase lag, and at N=28 the lattice chatters into the
wall. Predicting every vehicle forward over ``t_effect − t_sample`` removes that lag.

Predictors, same interface:
- :class:`~dgf_mav.flight.response_predictor.ResponsePredictor` (the default, ``model``): the
  vehicle's identified response profile (dead time, fast and slow modes, feed-forward gain,
  acceleration limit), per vehicle by dialect or as the mission names it, with its gain
  adapted online; it also inverts the model for guidance.
- :class:`ConstantVelocityPredictor`: ``q += v·h``. The minimum that works.
- :class:`VelocityLagPredictor` (``lag``, the earlier model, Smith-predictor style): we know which velocity setpoints we
  sent over the horizon and that the vehicle tracks them as a first-order lag with time
  constant τ and an acceleration limit, so we integrate that model from the sample. Better
  when the commanded velocity changes within the horizon (the hand-over at a hole).
:class:`NoPredictor` exists for ``--no-predict``, to show the failure.

Arrays are ``(N, D)`` for any D (the flight uses 3: north, east, down); times are mission
seconds on our clock.
"""
from __future__ import annotations

import math
from typing import Any, Protocol

import numpy as np

from dgf_mav.core.separation import Braking
from dgf_mav.flight.response_predictor import ResponsePredictor
from dgf_mav.identify.model import ResponseParams
from dgf_mav.identify.profile import dialect_profile, load_profile

__all__ = ["Predictor", "NoPredictor", "ConstantVelocityPredictor", "VelocityLagPredictor", "ResponsePredictor",
           "make_predictor", "bind_profiles", "bind_braking", "braking_from_response", "predictor_summary"]


class Predictor(Protocol):
    name: str

    def commanded(self, t_effect: float, v_sp: np.ndarray, a_ff: np.ndarray | None = None) -> None:
        """The setpoints just sent (velocity, acceleration feed-forward), in effect from ``t_effect``."""

    def predict(self, q: np.ndarray, v: np.ndarray, t_sample: np.ndarray, t_target: float) -> tuple[np.ndarray, np.ndarray]:
        """States at ``t_target`` from samples taken at ``t_sample`` (per vehicle)."""


def _horizon(t_sample: np.ndarray, t_target: float, max_horizon: float) -> np.ndarray:
    h = t_target - np.asarray(t_sample, dtype=float)
    # A vehicle never heard from has t_sample = -inf: do not extrapolate it anywhere.
    return np.clip(np.nan_to_num(h, nan=0.0, posinf=0.0, neginf=0.0), 0.0, max_horizon)


class NoPredictor:
    name = "none"

    def commanded(self, t_effect: float, v_sp: np.ndarray, a_ff: np.ndarray | None = None) -> None:
        pass

    def predict(self, q, v, t_sample, t_target):
        return np.array(q, dtype=float), np.array(v, dtype=float)


class ConstantVelocityPredictor:
    name = "constant_velocity"

    def __init__(self, max_horizon: float = 0.5) -> None:
        self.max_horizon = max_horizon

    def commanded(self, t_effect: float, v_sp: np.ndarray, a_ff: np.ndarray | None = None) -> None:
        pass

    def predict(self, q, v, t_sample, t_target):
        h = _horizon(t_sample, t_target, self.max_horizon)
        v = np.asarray(v, dtype=float)
        return np.asarray(q, dtype=float) + v * h[:, None], v.copy()


class VelocityLagPredictor:
    """The vehicle's velocity loop, replayed over the horizon: ``v' = (v_sp − v)/τ + a_ff``,
    horizontally limited to ``a_max`` (PX4's MPC_ACC_HOR_MAX), with the setpoints we sent."""

    name = "velocity_lag"

    def __init__(self, tau: float = 0.2, a_max: float | None = 5.0, max_horizon: float = 0.5,
                 step: float = 0.01, history: int = 64) -> None:
        self.tau = tau
        self.a_max = a_max
        self.max_horizon = max_horizon
        self.step = step
        self.size = history
        self._t: np.ndarray = np.empty(0)
        self._v: np.ndarray | None = None
        self._count = 0

    def commanded(self, t_effect: float, v_sp: np.ndarray, a_ff: np.ndarray | None = None) -> None:
        v_sp = np.asarray(v_sp, dtype=float)
        if self._v is None or self._v.shape[1:] != v_sp.shape:
            self._v = np.zeros((self.size,) + v_sp.shape)
            self._a = np.zeros((self.size,) + v_sp.shape)
            self._t = np.full(self.size, math.inf)
            self._count = 0
        # Kept sorted by time: a ring would need a roll per lookup; 64 rows shift cheaply.
        self._t = np.roll(self._t, -1)
        self._v = np.roll(self._v, -1, axis=0)
        self._a = np.roll(self._a, -1, axis=0)
        self._t[-1] = t_effect
        self._v[-1] = v_sp
        self._a[-1] = 0.0 if a_ff is None else a_ff
        self._count = min(self._count + 1, self.size)

    def predict(self, q, v, t_sample, t_target):
        q = np.array(q, dtype=float)
        v = np.array(v, dtype=float)
        h = _horizon(t_sample, t_target, self.max_horizon)
        if self._v is None or self._count == 0 or self._v.shape[1:] != v.shape:
            return q + v * h[:, None], v  # nothing commanded yet: constant velocity
        n = q.shape[0]
        m = max(1, int(math.ceil(float(h.max(initial=0.0)) / self.step)))
        dt = h / m  # (N,) per-vehicle substep
        times = self._t[-self._count:]
        vals = self._v[-self._count:]
        accs = self._a[-self._count:]
        t0 = t_target - h
        rows = np.arange(n)
        decay = 1.0 - np.exp(-dt / self.tau)
        for k in range(m):
            mid = t0 + (k + 0.5) * dt
            idx = np.searchsorted(times, mid, side="right") - 1
            known = idx >= 0
            j = np.maximum(idx, 0)
            v_sp = np.where(known[:, None], vals[j, rows], v)
            a_ff = np.where(known[:, None], accs[j, rows], 0.0)
            dv = (v_sp - v) * decay[:, None] + a_ff * dt[:, None]
            if self.a_max is not None:
                hor = dv[:, :2]
                norm = np.linalg.norm(hor, axis=1)
                limit = self.a_max * dt
                scale = np.where(norm > limit, limit / np.maximum(norm, 1e-12), 1.0)
                dv[:, :2] = hor * scale[:, None]
            v_next = v + dv
            q += 0.5 * (v + v_next) * dt[:, None]
            v = v_next
        return q, v


def make_predictor(kind: str, *, tau: float = 0.2, a_max: float | None = 5.0, response: str | None = None) -> Predictor:
    """``response``: the mission's ``vehicle.response`` (a shipped profile name or a file);
    a bad one is an InputError here, before anything flies."""
    if kind in ("model", ResponsePredictor.name):
        predictor = ResponsePredictor(load_profile(response).params if response else dialect_profile("px4").params)
        predictor.mission_profile = response
        return predictor
    if kind in ("lag", VelocityLagPredictor.name):
        return VelocityLagPredictor(tau=tau, a_max=a_max)
    if kind in ("cv", ConstantVelocityPredictor.name):
        return ConstantVelocityPredictor()
    if kind in ("none", "off"):
        return NoPredictor()
    raise ValueError(f"unknown predictor {kind!r} (model, lag, cv, none)")


def bind_profiles(predictor: Predictor, dialects: list[str | None]) -> None:
    """Once every vehicle's dialect is known: each follows the mission's profile if it names
    one, else its dialect's shipped profile."""
    if not isinstance(predictor, ResponsePredictor):
        return
    named = getattr(predictor, "mission_profile", None)
    profiles = []
    for d in dialects:
        prof = load_profile(named) if named else dialect_profile(d or "px4")
        profiles.append((prof.name, prof.params))
    predictor.use_profiles(profiles)


def braking_from_response(params: list[ResponseParams], max_accel: float) -> Braking:
    """The separation barrier's braking figures of real vehicles, from their identified responses.

    Lag: :attr:`ResponseParams.response_lag`. Deceleration: half the lower of the vehicle's
    and the mission's acceleration limits, as for the ideal vehicle."""
    lag = [p.response_lag for p in params]
    decel = [0.5 * min(p.accel_max, max_accel) for p in params]
    return Braking(lag=np.asarray(lag, dtype=float), decel=np.asarray(decel, dtype=float))


def bind_braking(controller: object, predictor: Predictor, dialects: list[str | None], *, max_accel: float,
                 max_speed: float) -> None:
    """Give a DGF controller each vehicle's braking figures (from the profile its predictor
    flies, else its dialect's shipped profile). Custom controllers without a barrier: nothing."""
    set_braking = getattr(controller, "set_braking", None)
    if set_braking is None:
        return
    if isinstance(predictor, ResponsePredictor) and predictor.n == len(dialects):
        params = [predictor.profiles[label] for label in predictor.labels]
    else:
        params = [dialect_profile(d or "px4").params for d in dialects]
    set_braking(braking_from_response(params, max_accel), max_closing=2.0 * max_speed)


def predictor_summary(predictor: Predictor) -> dict[str, Any]:
    """``metrics.json``'s ``predictor``: the model, its parameters, its in-flight prediction error."""
    out: dict[str, Any] = {"model": predictor.name}
    if isinstance(predictor, ResponsePredictor):
        out.update(predictor.summary())
        out.update(predictor.audit.summary())
    elif isinstance(predictor, VelocityLagPredictor):
        out["params"] = {"tau": predictor.tau, "accel_max": predictor.a_max}
    return out
