"""The velocity-response model: how a vehicle's measured velocity follows our setpoints.

Structure (chosen from real PX4 SIH and ArduCopter SITL records, see docs/response-model.md):
the setpoint arrives after a dead time ``delay``; an optional shaping lag ``shaping_tau``
(ArduCopter's jerk-limited input shaping reads as one) feeds two parallel first-order modes,
a *fast* mode (gain ``fast_gain``, time constant ``fast_tau``, its rate limited to
``accel_max`` horizontally) and a *slow* mode (``slow_gain``, ``slow_tau``). Velocity is their
sum, so the steady-state gain is ``fast_gain + slow_gain``; a PX4-like vehicle that reaches
85 % quickly and creeps on has a small slow mode, and the same slow mode is the tail it shows
after a stop. The acceleration fields (feed-forward) enter the fast mode scaled by ``ff_gain``.
The vertical axis is a first-order lag of its own with the same delay.

A second structure, the *loop* model, is the autopilot's own velocity loop on a draggy point
mass, selected by a profile with ``loop_p`` > 0: the commanded acceleration is
``loop_p·(v_sp − v) + I + ff_gain·a_ff − loop_d·A`` (``I`` integrates ``loop_i·(v_sp − v)``;
``A`` is the achieved thrust acceleration, reaching the command through a lag ``thrust_tau``,
its norm limited to ``accel_max``) and the vehicle accelerates by ``A − drag·v``. That is PX4's
PID velocity controller (MPC_XY_VEL_P/I/D_ACC) on SIH's linear drag (SIH_KDV / SIH_MASS), and
it is why the two-mode model failed in closed loop: when ``fly`` keeps ``v_sp`` near the
measured velocity, PX4's integrator does not charge, and the drag eats the feed-forward (the
two-mode model's slow mode charges from ``v_sp`` alone and promised acceleration that never
came; docs/response-model.md). The fast/slow parameters are unused by the loop model.

The model is deliberately small: a handful of numbers a profile file can carry, that a mock
can reproduce per vehicle and a predictor can replay over a 0.5 s horizon at every cycle.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

__all__ = ["ResponseParams", "simulate", "PARAM_BOUNDS"]


@dataclass(frozen=True)
class ResponseParams:
    delay: float = 0.05  # s
    shaping_tau: float = 0.0  # s, 0 = none
    fast_tau: float = 0.2  # s
    fast_gain: float = 1.0
    slow_tau: float = 5.0  # s
    slow_gain: float = 0.0
    ff_gain: float = 1.0  # fraction of the acceleration feed-forward the vehicle applies
    accel_max: float = 5.0  # m/s², horizontal norm of the fast mode's rate
    z_tau: float = 0.3  # s
    z_gain: float = 1.0
    # The loop model (used when loop_p > 0): the autopilot's velocity PID and the drag it fights.
    loop_p: float = 0.0  # 1/s
    loop_i: float = 0.0  # 1/s^2
    loop_d: float = 0.0  # on the achieved acceleration
    drag: float = 0.0  # 1/s
    thrust_tau: float = 0.0  # s, commanded to achieved acceleration

    @property
    def is_loop(self) -> bool:
        return self.loop_p > 0.0

    @property
    def gain(self) -> float:
        """Steady-state gain: measured / commanded speed after a long step (a loop with an
        integrator gets there, however slowly)."""
        if self.is_loop:
            return 1.0 if self.loop_i > 0.0 else self.loop_p / (self.loop_p + self.drag)
        return self.fast_gain + self.slow_gain

    @property
    def response_lag(self) -> float:
        """Seconds until the vehicle has mostly answered a change: dead time plus the loop's
        own time constant (for the two-mode model, the fast mode stretched by how little of
        a change it delivers: PX4 SIH's 65 % makes it brake late)."""
        if self.is_loop:
            return self.delay + self.thrust_tau + (1.0 + self.loop_d) / (self.loop_p + self.drag)
        return self.delay + self.shaping_tau + self.fast_tau / min(max(self.fast_gain, 0.2), 1.0)

    def as_dict(self) -> dict[str, float]:
        """Only the parameters the structure uses (a two-mode profile has no loop keys)."""
        loop = {"loop_p", "loop_i", "loop_d", "drag", "thrust_tau"}
        modes = {"shaping_tau", "fast_tau", "fast_gain", "slow_tau", "slow_gain"}
        skip = modes if self.is_loop else loop
        return {k: round(float(v), 4) for k, v in asdict(self).items() if k not in skip}

    @classmethod
    def from_dict(cls, data: dict[str, float]) -> "ResponseParams":
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown response parameter(s): {', '.join(unknown)}")
        values = {k: float(v) for k, v in data.items()}
        for k, v in values.items():
            lo, hi = PARAM_BOUNDS[k]
            if not (math.isfinite(v) and lo <= v <= hi):
                raise ValueError(f"response parameter {k} = {v} outside {lo}-{hi}")
        return cls(**values)


# Physically sensible ranges: the fit searches inside them and a profile outside is refused.
PARAM_BOUNDS: dict[str, tuple[float, float]] = {
    "delay": (0.0, 0.5),
    "shaping_tau": (0.0, 2.0),
    "fast_tau": (0.05, 3.0),
    "fast_gain": (0.2, 1.5),
    "slow_tau": (0.5, 60.0),
    "slow_gain": (-0.5, 1.0),
    "ff_gain": (0.0, 2.0),
    "accel_max": (0.5, 20.0),
    "z_tau": (0.02, 5.0),
    "z_gain": (0.2, 1.5),
    "loop_p": (0.0, 10.0),
    "loop_i": (0.0, 10.0),
    "loop_d": (0.0, 1.0),
    "drag": (0.0, 5.0),
    "thrust_tau": (0.0, 1.0),
}


def simulate(p: ResponseParams, t: np.ndarray, v_sp: np.ndarray, a_ff: np.ndarray,
             v0: np.ndarray | None = None) -> np.ndarray:
    """Velocities (len(t), 3) at uniform times ``t`` for setpoints held at those times.

    ``v_sp``/``a_ff`` are (len(t), 3) setpoints *as sent* at each time; the delay shifts them.
    ``v0``: the measured velocity at ``t[0]`` (taken as all in the fast mode; for the loop
    model, as flown steadily, the integrator holding the drag)."""
    if p.is_loop:
        return _simulate_loop(p, t, v_sp, a_ff, v0)
    n = len(t)
    dt = float(t[1] - t[0]) if n > 1 else 0.02
    u, a = _delayed(v_sp, p.delay / dt), _delayed(a_ff, p.delay / dt, fill_zero=True)
    xf = [0.0, 0.0, 0.0] if v0 is None else [float(x) for x in v0]
    xs = [0.0, 0.0]
    sh = list(xf)  # the shaped setpoint starts where the vehicle is
    k_sh = 1.0 - math.exp(-dt / p.shaping_tau) if p.shaping_tau > 1e-6 else 1.0
    k_s = 1.0 - math.exp(-dt / p.slow_tau)
    k_z = 1.0 - math.exp(-dt / p.z_tau)
    lim = p.accel_max * dt
    fg, sg, ff, ft, zg = p.fast_gain, p.slow_gain, p.ff_gain, p.fast_tau, p.z_gain
    out = np.empty((n, 3))
    # Plain floats: this loop runs for every residual evaluation of the fit.
    for k, (un, ue, ud), (an, ae, _) in zip(range(n), u.tolist(), a.tolist()):
        out[k] = (xf[0] + xs[0], xf[1] + xs[1], xf[2])
        sh[0] += (un - sh[0]) * k_sh
        sh[1] += (ue - sh[1]) * k_sh
        # Fast mode, horizontal: rate (g·u − x)/τ + ff·a, its norm limited to accel_max.
        dn = ((fg * sh[0] - xf[0]) / ft + ff * an) * dt
        de = ((fg * sh[1] - xf[1]) / ft + ff * ae) * dt
        norm = math.hypot(dn, de)
        if norm > lim:
            dn, de = dn * lim / norm, de * lim / norm
        xf[0] += dn
        xf[1] += de
        xs[0] += (sg * sh[0] - xs[0]) * k_s
        xs[1] += (sg * sh[1] - xs[1]) * k_s
        xf[2] += (zg * ud - xf[2]) * k_z
    return out


def _simulate_loop(p: ResponseParams, t: np.ndarray, v_sp: np.ndarray, a_ff: np.ndarray,
                   v0: np.ndarray | None) -> np.ndarray:
    n = len(t)
    dt = float(t[1] - t[0]) if n > 1 else 0.02
    u, a = _delayed(v_sp, p.delay / dt), _delayed(a_ff, p.delay / dt, fill_zero=True)
    start = np.zeros(3) if v0 is None else np.asarray(v0, dtype=float)
    vn, ve, vd = (float(x) for x in start)
    i_n, i_e = p.drag * vn, p.drag * ve  # flying steadily: the integrator holds the drag
    an, ae = i_n, i_e
    k_th = 1.0 - math.exp(-dt / p.thrust_tau) if p.thrust_tau > 1e-6 else 1.0
    k_z = 1.0 - math.exp(-dt / p.z_tau)
    kp, ki, kd, c, ff, lim, zg = p.loop_p, p.loop_i, p.loop_d, p.drag, p.ff_gain, p.accel_max, p.z_gain
    out = np.empty((n, 3))
    for k, (un, ue, ud), (fn, fe, _) in zip(range(n), u.tolist(), a.tolist()):
        out[k] = (vn, ve, vd)
        en, ee = un - vn, ue - ve
        cn = kp * en + i_n + ff * fn - kd * an
        ce = kp * ee + i_e + ff * fe - kd * ae
        norm = math.hypot(cn, ce)
        if norm > lim:
            cn, ce = cn * lim / norm, ce * lim / norm
        an += (cn - an) * k_th
        ae += (ce - ae) * k_th
        vn += (an - c * vn) * dt
        ve += (ae - c * ve) * dt
        i_n += ki * en * dt
        i_e += ki * ee * dt
        vd += (zg * ud - vd) * k_z
    return out


def _delayed(x: np.ndarray, shift: float, *, fill_zero: bool = False) -> np.ndarray:
    """``x`` delayed by a fractional number of samples (linear interpolation keeps the fit's
    cost continuous in the delay); the start is padded with the first row (or zeros)."""
    lag = int(math.floor(shift))
    frac = shift - lag
    pad = np.zeros((lag + 1, x.shape[1])) if fill_zero else np.repeat(x[:1], lag + 1, axis=0)
    padded = np.vstack([pad, x])
    n = len(x)
    now = padded[1:n + 1]  # x delayed by `lag` samples
    older = padded[:n]  # ... by `lag + 1`
    return (1.0 - frac) * now + frac * older
