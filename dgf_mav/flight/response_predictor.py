"""The identified response model as a predictor, adapted online per vehicle, and its inverse.

Why: a vehicle does not do what we command. Real PX4 SIH reaches 65 % of a velocity step in
~0.3 s and creeps to the rest over ~7 s (and trails the same way after a stop); ArduCopter
starts ~0.35 s late and is limited to ~2.8 m/s². A predictor that assumes a 0.2 s lag with
perfect tracking predicts motion that does not happen. This one replays the setpoints we sent
through each vehicle's response profile (``dgf-mav identify``; see docs/response-model.md):
dead time, a fast and a slow first-order mode, feed-forward gain, acceleration limit.

The slow mode cannot be measured directly, so a shadow copy of the model runs open-loop on
the setpoints actually sent; its slow-mode state says how much of the measured velocity is
the slow mode. The same shadow adapts each vehicle's steady-state gain online: the ratio of
measured to shadow velocity, exponentially weighted, only while the vehicle is commanded to
move and the shadow's fast mode has settled (so a merely slower vehicle is not read as a
weaker one), bounded to [GAIN_MIN, GAIN_MAX] and ignoring samples whose residual is absurd, so bad
telemetry can bias it only within those bounds and never make it diverge.

:meth:`compensate` inverts the model for guidance: the velocity setpoint whose modelled
acceleration is the one the core asked for, so a vehicle that delivers 65 % of a step at
first is asked for more, and one that integrates the feed-forward (ArduCopter) for less.

Vehicles whose profile is the *loop* model (PX4: its velocity PID on a draggy point mass, see
:mod:`dgf_mav.identify.model`) are stepped by that model instead. Their hidden state is the
autopilot's integrator, which is observed from the telemetry rather than replayed (the model is
run from each sample to the next, and what it missed corrects the integrator); the inverse
leads the setpoint by the drag the integrator has not paid, and they are predicted through
their thrust lag as well as their dead time. No gain adaptation and no braking cut for them.
"""
from __future__ import annotations

import math

import numpy as np

from dgf_mav.core.vectors import clamp_norm
from dgf_mav.flight.prediction_audit import PredictionAudit
from dgf_mav.identify.model import ResponseParams

__all__ = ["ResponsePredictor", "GAIN_MIN", "GAIN_MAX"]

GAIN_MIN, GAIN_MAX = 0.7, 1.3  # bounds of the online gain correction
ADAPT_TAU_S = 20.0  # memory of the gain estimate, mission seconds
ADAPT_MIN_SPEED = 0.5  # m/s of shadow speed before a sample says anything about the gain
ADAPT_MAX_RESIDUAL = 3.0  # m/s: a sample this far from the model is telemetry trouble, not gain
ADAPT_SETTLED = 0.3  # m/s²: only samples where the shadow's fast mode has settled speak for the gain

_FIELDS = ("delay", "shaping_tau", "fast_tau", "fast_gain", "slow_tau", "slow_gain", "ff_gain", "accel_max",
           "z_tau", "z_gain", "loop_p", "loop_i", "loop_d", "drag", "thrust_tau")
LOOP_OBSERVER_S = 2.0  # s over which a velocity the loop model missed corrects its integrator
LOOP_MAX_INNOVATION = 1.0  # m/s missed between two samples: telemetry trouble, not acceleration
LOOP_MAX_GAP_S = 0.3  # s: across a longer telemetry gap the integrator is not corrected


class ResponsePredictor:
    name = "response_model"

    def __init__(self, params: ResponseParams = ResponseParams(), *, max_horizon: float = 0.8, step: float = 0.02, history: int = 96, adapt: bool = True) -> None:
        self.default = params
        self.max_horizon = max_horizon
        self.step = step
        self.size = history
        self.adapt = adapt
        self.n = 0
        self.audit = PredictionAudit()
        self.mission_profile: str | None = None
        self.labels: list[str] = []
        self._t = np.full(history, math.inf)
        self._count = 0

    # ---- parameters ------------------------------------------------------------------------
    def _ensure(self, n: int) -> None:
        if self.n == n:
            return
        self.n = n
        self.p = {k: np.full(n, float(getattr(self.default, k))) for k in _FIELDS}
        self.labels = ["default"] * n
        self.profiles: dict[str, ResponseParams] = {"default": self.default}
        self.gain = np.ones(n)
        self._num = np.zeros(n)
        self._den = np.zeros(n)
        self.xs = np.zeros((n, 2))  # shadow slow mode (nominal gain)
        self.xf = np.zeros((n, 2))  # shadow fast mode
        self.sh_t = -math.inf
        self._v = np.zeros((self.size, n, 3))
        self._a = np.zeros((self.size, n, 3))
        self._t = np.full(self.size, math.inf)
        self._count = 0
        self._last_sample = np.full(n, -math.inf)
        self.end_xf = np.zeros((n, 2))
        self.end_xs = np.zeros((n, 2))
        self.loop = np.full(n, self.default.is_loop)
        self.integ = np.zeros((n, 2))  # loop model: the autopilot's velocity integrator, observed
        self._prev_v = np.zeros((n, 2))  # the last sample's horizontal velocity

    def set_profile(self, i: int, params: ResponseParams, label: str) -> None:
        """Vehicle ``i`` follows ``params`` (its dialect's profile, or the mission's)."""
        for k in _FIELDS:
            self.p[k][i] = float(getattr(params, k))
        self.loop[i] = params.is_loop
        self.labels[i] = label
        self.profiles[label] = params

    def use_profiles(self, profiles: list[tuple[str, ResponseParams]]) -> None:
        self._ensure(len(profiles))
        for i, (label, params) in enumerate(profiles):
            self.set_profile(i, params, label)

    # ---- history ---------------------------------------------------------------------------
    def commanded(self, t_effect: float, v_sp: np.ndarray, a_ff: np.ndarray | None = None) -> None:
        v_sp = np.asarray(v_sp, dtype=float)
        self._ensure(v_sp.shape[0])
        a = np.zeros_like(v_sp) if a_ff is None else np.asarray(a_ff, dtype=float)
        self._advance_shadow(t_effect)
        for hist in (self._t, self._v, self._a):  # oldest out, in place (np.roll copies all three)
            hist[:-1] = hist[1:]
        self._t[-1], self._v[-1], self._a[-1] = t_effect, v_sp, a
        self._count = min(self._count + 1, self.size)

    def _lookup(self, t: np.ndarray, fallback: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Setpoints in effect at per-vehicle times ``t`` (before the first: ``fallback``, no ff)."""
        if not self._count:
            return fallback, np.zeros_like(fallback)
        idx = np.searchsorted(self._t[-self._count:], t, side="right") - 1
        known = idx >= 0
        j = np.maximum(idx, 0) + (self.size - self._count)
        rows = np.arange(self.n)
        v, a = self._v[j, rows], self._a[j, rows]
        if known.all():  # the usual case: every time is inside the history
            return v, a
        return np.where(known[:, None], v, fallback), np.where(known[:, None], a, 0.0)

    def _lag(self) -> np.ndarray:
        return self.p["delay"] + self.p["shaping_tau"]  # a short shaping lag acts like dead time

    def _advance_shadow(self, t: float) -> None:
        """Run the open-loop shadow (nominal gain) up to ``t`` on the setpoints sent (two-mode
        vehicles only use it: a swarm of loop vehicles skips it)."""
        if self._count == 0 or not math.isfinite(self.sh_t) or self.loop.all():
            self.sh_t = t
            return
        span = min(t - self.sh_t, 2.0)
        if span <= 0:
            return
        m = max(1, int(math.ceil(span / self.step)))
        dt = span / m
        for k in range(m):
            tk = self.sh_t + (k + 0.5) * dt - self._lag()
            u, a = self._lookup(tk, np.zeros((self.n, 3)))
            self.xf, self.xs = self._model_step(self.xf, self.xs, u[:, :2], a[:, :2], dt, np.ones(self.n))
        self.sh_t = t

    def _loop_consts(self, dt: float | np.ndarray) -> tuple[np.ndarray | float, np.ndarray, tuple[np.ndarray, ...]]:
        """What every substep of one integration shares: the step as a column, the thrust lag's
        discrete factor and the gains as columns. Computed once per call, not per substep: the
        predictor runs ~13 substeps per cycle for every vehicle, and at N=28 and 4x the ground
        loop has 12.5 ms per cycle on a core it shares with the telemetry."""
        p = self.p
        dt_arr = np.asarray(dt, dtype=float)
        dt_col = dt_arr.reshape(-1, 1) if np.ndim(dt) else dt
        tau = np.maximum(p["thrust_tau"], 1e-6)
        k_th = np.where(p["thrust_tau"] > 1e-6, 1.0 - np.exp(-dt_arr / tau), 1.0)
        cols = tuple(p[k][:, None] for k in ("loop_p", "ff_gain", "loop_d", "drag", "loop_i"))
        return dt_col, np.reshape(k_th, (-1, 1)), cols

    def _loop_step(self, acc: np.ndarray, integ: np.ndarray, v: np.ndarray, u: np.ndarray, a: np.ndarray,
                   consts: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One step of the loop model: (achieved thrust acceleration, integrator, velocity);
        ``consts`` from :meth:`_loop_consts`."""
        dt_col, k_th, (kp, ff, kd, drag, ki) = consts
        e = u - v
        cmd = clamp_norm(kp * e + integ + ff * a - kd * acc, self.p["accel_max"])
        acc = acc + (cmd - acc) * k_th
        v = v + (acc - drag * v) * dt_col
        return acc, integ + ki * e * dt_col, v

    def _loop_start(self, v: np.ndarray, u: np.ndarray, a: np.ndarray) -> np.ndarray:
        """The loop's thrust acceleration at a sample, taken as settled on the setpoint then in
        effect. Why not carried from sample to sample: it lags by only ~0.1 s, and carrying it
        flew slower in sim (seeds 0-2: 40.8/39.9/37.6 s against 39.9/39.0/37.3) and real PX4
        kept less separation after the passage in 2 runs (truth 4.06-4.08 m against 4.47-4.57)."""
        p = self.p
        cmd = (p["loop_p"][:, None] * (u - v) + self.integ + p["ff_gain"][:, None] * a) / (1.0 + p["loop_d"][:, None])
        return clamp_norm(cmd, p["accel_max"])

    def _model_step(self, xf: np.ndarray, xs: np.ndarray, u: np.ndarray, a: np.ndarray, dt: float | np.ndarray,
                    gain: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p = self.p
        dt_col = np.asarray(dt, dtype=float).reshape(-1, 1) if np.ndim(dt) else dt
        rate = (gain[:, None] * p["fast_gain"][:, None] * u - xf) / p["fast_tau"][:, None] + p["ff_gain"][:, None] * a
        norm = np.hypot(rate[:, 0], rate[:, 1])
        rate = rate * np.minimum(1.0, p["accel_max"] / np.maximum(norm, 1e-9))[:, None]
        k_s = 1.0 - np.exp(-np.asarray(dt, dtype=float) / p["slow_tau"])
        xs = xs + (gain[:, None] * p["slow_gain"][:, None] * u - xs) * np.reshape(k_s, (-1, 1))
        return xf + rate * dt_col, xs

    # ---- prediction ------------------------------------------------------------------------
    def predict(self, q, v, t_sample, t_target):
        q = np.array(q, dtype=float)
        v = np.array(v, dtype=float)
        n = q.shape[0]
        self._ensure(n)
        t_sample = np.asarray(t_sample, dtype=float)
        self._learn(v, t_sample)
        moving = np.linalg.norm(v[:, :2], axis=1) > 0.3
        self.audit.observe(self, q, v, t_sample, moving)
        # A loop vehicle's acceleration follows its command through the thrust lag as well: predict
        # to when it has (mostly) happened. Without it the lattice chattered on the mock's PX4 at
        # ±8 m/s² for 8 s after the start (the ideal sim settles in 2); with it, it flies like the sim.
        h = t_target + self.p["delay"] + self.p["thrust_tau"] - t_sample
        h = np.clip(np.nan_to_num(h, nan=0.0, posinf=0.0, neginf=0.0), 0.0, self.max_horizon)
        q, v, xf, xs = self._integrate(q, v, t_sample, h)
        self.end_xf, self.end_xs = xf, xs
        return q, v

    def _integrate(self, q: np.ndarray, v: np.ndarray, t_sample: np.ndarray, h: np.ndarray,
                   marks: dict[int, list] | None = None):
        """Model from the samples over per-vehicle horizons ``h``; (q, v, fast, slow) at the end.
        ``marks``: substep number -> list that receives a copy of ``q`` after that substep."""
        xs = self.xs * self.gain[:, None]
        xf = v[:, :2] - xs
        if self._count == 0:
            return q + v * h[:, None], v, xf, xs
        m = max(1, int(math.ceil(float(h.max(initial=0.0)) / self.step)))
        dt = h / m
        t0 = np.where(np.isfinite(t_sample), t_sample, 0.0)
        k_z = 1.0 - np.exp(-dt / self.p["z_tau"])
        lag = self._lag()
        loop = self.loop[:, None]
        any_loop, all_loop = bool(self.loop.any()), bool(self.loop.all())
        if any_loop:  # loop rows: xf is the thrust acceleration, xs the integrator
            u0, a0 = self._lookup(t0 - lag, v)
            xf = np.where(loop, self._loop_start(v[:, :2], u0[:, :2], a0[:, :2]), xf)
            xs = np.where(loop, self.integ, xs)
        consts = self._loop_consts(dt) if any_loop else ()
        for k in range(m):
            u, a = self._lookup(t0 + (k + 0.5) * dt - lag, v)
            v_old = v.copy()
            if all_loop:  # PX4 swarms: the two-mode step would be thrown away
                xf, xs, v[:, :2] = self._loop_step(xf, xs, v[:, :2], u[:, :2], a[:, :2], consts)
            elif any_loop:
                lf, ls, lv = self._loop_step(xf, xs, v[:, :2], u[:, :2], a[:, :2], consts)
                xf, xs = self._model_step(xf, xs, u[:, :2], a[:, :2], dt, self.gain)
                xf, xs = np.where(loop, lf, xf), np.where(loop, ls, xs)
                v[:, :2] = np.where(loop, lv, xf + xs)
            else:
                xf, xs = self._model_step(xf, xs, u[:, :2], a[:, :2], dt, self.gain)
                v[:, :2] = xf + xs
            v[:, 2] = v[:, 2] + (self.p["z_gain"] * u[:, 2] - v[:, 2]) * k_z
            q += 0.5 * (v_old + v) * dt[:, None]
            if marks is not None and k + 1 in marks:
                marks[k + 1].append(q.copy())
        return q, v, xf, xs

    def _learn(self, v: np.ndarray, t_sample: np.ndarray) -> None:
        """Online gain: measured vs shadow velocity on fresh samples, bounded and forgetting."""
        fresh = np.isfinite(t_sample) & (t_sample > self._last_sample)
        self._observe_integrator(v, t_sample, fresh)
        if not self.adapt or not fresh.any() or self.loop.all():
            self._last_sample = np.where(fresh, t_sample, self._last_sample)
            return
        dt = np.where(np.isfinite(self._last_sample), t_sample - self._last_sample, 0.0)
        self._last_sample = np.where(fresh, t_sample, self._last_sample)
        shadow = self.xf + self.xs
        speed2 = np.sum(shadow ** 2, axis=1)
        resid = np.linalg.norm(v[:, :2] - self.gain[:, None] * shadow, axis=1)
        # While the fast mode is still moving, a vehicle that is merely slower than its profile
        # would read as one with less gain: learn only from settled stretches.
        target = self.p["fast_gain"][:, None] * self._lookup(np.full(self.n, self.sh_t) - self._lag(),
                                                             np.zeros((self.n, 3)))[0][:, :2]
        settling = np.linalg.norm(target - self.xf, axis=1) / self.p["fast_tau"]
        use = fresh & (speed2 > ADAPT_MIN_SPEED ** 2) & (resid < ADAPT_MAX_RESIDUAL) & (settling < ADAPT_SETTLED)
        use &= ~self.loop  # a loop vehicle's shortfall is its drag and integrator, modelled as such
        forget = np.exp(-np.clip(dt, 0.0, 1.0) / ADAPT_TAU_S)
        self._num = np.where(fresh, self._num * forget, self._num) + np.where(use, np.sum(v[:, :2] * shadow, axis=1), 0)
        self._den = np.where(fresh, self._den * forget, self._den) + np.where(use, speed2, 0.0)
        # Prior of 10 samples at gain 1: a few samples cannot swing it.
        prior = 10.0 * ADAPT_MIN_SPEED ** 2
        self.gain = np.clip((self._num + prior) / (self._den + prior), GAIN_MIN, GAIN_MAX)

    def _observe_integrator(self, v: np.ndarray, t_sample: np.ndarray, fresh: np.ndarray) -> None:
        """Loop vehicles: track the autopilot's velocity integrator (plus whatever else the
        model misses, slowly varying) from the telemetry. From the previous sample, the model
        is run over the setpoints then in effect; the integrator charges as the model says, and
        the velocity the model missed (measured minus modelled) corrects it, as a constant
        acceleration would, over ``LOOP_OBSERVER_S``.

        Why measured and not replayed open-loop: it is the state that says how much of the
        drag is already paid for. Real PX4 N=8 with the integrator charged by the model alone
        cruised at 1.1 m/s for 10 s with 0.3 m/s² asked (72 s flight): in flight its integrator
        held less than the model's, and the vehicle delivered nothing. Bounded (innovation,
        gaps and result) so bad telemetry cannot wind it up."""
        prev_t, prev_v = self._last_sample, self._prev_v
        self._prev_v = np.where(fresh[:, None], v[:, :2], prev_v)
        if not self.loop.any() or self._count == 0:
            return
        span = np.where(fresh & np.isfinite(prev_t), t_sample - prev_t, 0.0)
        usable = self.loop & (span > 0.0) & (span <= LOOP_MAX_GAP_S)
        if not usable.any():
            return
        m = max(1, int(math.ceil(float(span.max()) / self.step)))
        dt = span / m
        t0 = np.where(usable, prev_t, 0.0)
        vm, integ = prev_v.copy(), self.integ.copy()
        lag = self._lag()
        u0, a0 = self._lookup(t0 - lag, np.zeros((self.n, 3)))
        acc = self._loop_start(vm, u0[:, :2], a0[:, :2])
        consts = self._loop_consts(dt)
        zero = np.zeros((self.n, 3))
        for k in range(m):
            u, a = self._lookup(t0 + (k + 0.5) * dt - lag, zero)
            acc, integ, vm = self._loop_step(acc, integ, vm, u[:, :2], a[:, :2], consts)
        missed = v[:, :2] - vm
        # A sample the model misses by more than LOOP_MAX_INNOVATION (or one run from such a
        # sample) is telemetry trouble: the integrator keeps its value across it.
        usable &= np.hypot(missed[:, 0], missed[:, 1]) < LOOP_MAX_INNOVATION
        integ = clamp_norm(integ + (1.0 + self.p["loop_d"][:, None]) * missed / LOOP_OBSERVER_S, self.p["accel_max"])
        self.integ = np.where(usable[:, None], integ, self.integ)

    # ---- guidance --------------------------------------------------------------------------
    def compensate(self, v_pred: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """Horizontal velocity setpoints whose modelled acceleration (with ``u`` as feed-forward)
        is ``u``, from the modes predicted by the last :meth:`predict`; bounded about the plain
        law ``v_pred + u·dt`` so a wrong model cannot ask for much more than that."""
        p, g = self.p, self.gain[:, None]
        xf, xs = self.end_xf, self.end_xs
        if xf.shape != v_pred.shape:
            return v_pred + u * dt
        fast, slow = g * (p["fast_gain"] / p["fast_tau"])[:, None], g * (p["slow_gain"] / p["slow_tau"])[:, None]
        want = (xf / p["fast_tau"][:, None] + xs / p["slow_tau"][:, None] + u * (1.0 - p["ff_gain"][:, None]))
        v_sp = want / np.maximum(fast + slow, 1e-3)
        if self.loop.any():
            # Loop vehicles: the setpoint lead under which the PID, with ``u`` as feed-forward,
            # commands ``u`` plus the drag at the predicted velocity (xs is the integrator).
            kd = p["loop_d"][:, None]
            cmd = u + p["drag"][:, None] * v_pred  # what the thrust must give for u after the drag
            lead = (cmd - xs - p["ff_gain"][:, None] * u + kd * xf) / np.maximum(p["loop_p"], 1e-3)[:, None]
            v_sp = np.where(self.loop[:, None], v_pred + lead, v_sp)
        plain = v_pred + u * dt
        speed = np.linalg.norm(v_pred, axis=1, keepdims=True)
        bound = np.maximum(0.5, 0.6 * speed)
        delta = v_sp - plain
        norm = np.linalg.norm(delta, axis=1, keepdims=True)
        delta = delta * np.minimum(1.0, bound / np.maximum(norm, 1e-9))
        # While braking, never more speed than the vehicle has. The inverse may ask for more (it
        # counts on the slow mode to give way), but when the model is wrong that holds the speed:
        # with a feed-forward gain of 1.14 (the open-loop fit) real PX4 kept 2 m/s for 20 s with
        # 1.9 m/s² of braking asked, until it left the geofence 50 m beyond its target. Not for
        # loop vehicles: their lead pays the drag, and cutting it made every gentle braking a
        # hard one (drag·v), which kept the lattice chattering.
        v_sp = plain + delta
        ahead = np.where(speed > 0.1, v_pred / np.maximum(speed, 0.1), 0.0)
        braking = (np.einsum("ij,ij->i", u, ahead) < 0.0) & ~self.loop
        over = np.einsum("ij,ij->i", v_sp - v_pred, ahead)
        excess = np.where(braking, np.maximum(over, 0.0), 0.0)
        return v_sp - excess[:, None] * ahead

    # ---- report ----------------------------------------------------------------------------
    def summary(self) -> dict:
        if not self.labels:  # never bound to vehicles (the flight ended before readiness)
            return {"model": self.name, "profiles": {}, "vehicle_profile": []}
        return {"model": self.name, "profiles": {k: v.as_dict() for k, v in self.profiles.items()
                                                 if k in self.labels},
                "vehicle_profile": list(self.labels),
                "gain_adapted": [round(float(g), 3) for g in self.gain]}
