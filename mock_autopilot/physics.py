"""Swarm-wide multicopter point-mass physics: one numpy step moves every vehicle.

Why a point mass with an identified velocity response and not a rigid-body model: the ground
controller only sees the autopilot's *closed* position/velocity loop. That loop was measured
on real PX4 SIH and ArduCopter SITL (``dgf-mav identify``) and is reproduced here per vehicle
from its response profile (:mod:`mock_autopilot.response`): the velocity target reaches the
loop after a dead time, passes an optional shaping lag, and feeds a fast first-order mode
(rate-limited to the acceleration limit, plus the acceleration feed-forward times its gain)
and a slow mode in parallel; velocity is their sum. PX4's 15 % shortfall and its slow tail
after a stop are that slow mode. A profile with ``loop_p`` > 0 is instead flown as the
autopilot's velocity PID on a point mass with linear drag (PX4 on SIH, whose drag the
feed-forward alone never overcomes while the setpoint tracks the velocity: in closed loop that
is what real PX4 did and the two modes did not). The vertical axis is a first-order lag. Vectorised over all
vehicles, 200 vehicles at 200 Hz stay well under a millisecond per step.

Frame: each vehicle's own local NED about its spawn point, ground at z = 0 (z down).
All per-vehicle quantities are rows of arrays indexed by vehicle; the autopilot writes the
command arrays (``axis_mode``, ``pos_sp``, ``vel_sp``, ``acc_sp``, ...) and reads the state.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mock_autopilot.response import IDEAL, Response

GRAVITY = 9.80665

# Per-axis command modes (what the autopilot asks the inner loop to track on that axis).
AXIS_HOLD = 0  # brake to zero velocity (no setpoint for this axis)
AXIS_POSITION = 1  # P controller on position, velocity setpoint as feed-forward
AXIS_VELOCITY = 2  # track velocity, acceleration as feed-forward
AXIS_ACCEL = 3  # acceleration only

PLAIN_TAU = 0.2  # s, first-order loop of the autopilot's own position modes

YAW_HOLD = 0
YAW_ANGLE = 1
YAW_RATE = 2


@dataclass(frozen=True)
class Limits:
    """PX4 defaults (verified in PX4 mc_pos_control params): the vehicle's envelope.

    ``acc_hor_max`` is MPC_ACC_HOR_MAX (velocity-controlled modes, offboard); ``acc_hor`` is
    MPC_ACC_HOR (auto modes such as Hold braking). Vertical acceleration limits are
    MPC_ACC_UP_MAX / MPC_ACC_DOWN_MAX.
    """

    xy_vel_max: float = 12.0  # MPC_XY_VEL_MAX
    acc_hor_max: float = 5.0  # MPC_ACC_HOR_MAX
    acc_hor: float = 3.0  # MPC_ACC_HOR
    z_vel_max_up: float = 3.0  # MPC_Z_VEL_MAX_UP
    z_vel_max_dn: float = 1.5  # MPC_Z_VEL_MAX_DN
    acc_up_max: float = 4.0  # MPC_ACC_UP_MAX
    acc_down_max: float = 3.0  # MPC_ACC_DOWN_MAX
    xy_p: float = 0.95  # MPC_XY_P
    z_p: float = 1.0  # MPC_Z_P
    yaw_rate_max: float = np.deg2rad(200.0)  # MPC_YAWRAUTO_MAX-ish
    spool_up_s: float = 1.0  # COM_SPOOLUP_TIME: no lift right after arming
    land_detect_s: float = 1.0  # time on the ground, still, before "landed" is declared


def _clip(x: np.ndarray, lo: float | np.ndarray, hi: float | np.ndarray) -> np.ndarray:
    """``np.clip`` without its overhead, which on 28 rows cost more than the arithmetic."""
    return np.minimum(np.maximum(x, lo), hi)


def _limit_norm(v: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """Rows of ``v`` (N, 2) scaled down to norm ``limit`` (N,)."""
    norm = np.hypot(v[:, 0], v[:, 1])
    return v * np.minimum(1.0, limit / np.maximum(norm, 1e-9))[:, None]


class SwarmPhysics:
    """State and command arrays for ``n`` vehicles, stepped together."""

    def __init__(self, n: int, *, limits: Limits = Limits(), rate: float = 200.0) -> None:
        self.n = n
        self.limits = limits
        self.pos = np.zeros((n, 3))
        self.vel = np.zeros((n, 3))
        self.acc = np.zeros((n, 3))  # achieved acceleration of the last step (for attitude)
        self.yaw = np.zeros(n)
        self.yaw_rate = np.zeros(n)
        # Commands (written by the autopilot).
        self.axis_mode = np.zeros((n, 3), dtype=np.int8)
        self.pos_sp = np.zeros((n, 3))
        self.vel_sp = np.zeros((n, 3))
        self.acc_sp = np.zeros((n, 3))
        # Reported minus flown velocity (mock_autopilot.estimate's report bias): the autopilot
        # steers its reported velocity, so the vehicle flies every velocity target less this.
        self.vel_bias = np.zeros((n, 3))
        self.yaw_mode = np.zeros(n, dtype=np.int8)
        self.yaw_sp = np.zeros(n)
        self.yaw_rate_sp = np.zeros(n)
        # Per-vehicle limits, so PARAM_SET on one vehicle changes only that vehicle.
        self.xy_vel_max = np.full(n, limits.xy_vel_max)
        self.acc_hor_max = np.full(n, limits.acc_hor_max)
        self.z_vel_max_up = np.full(n, limits.z_vel_max_up)
        self.z_vel_max_dn = np.full(n, limits.z_vel_max_dn)
        # Motors and ground.
        self.armed = np.zeros(n, dtype=bool)
        self.armed_at = np.zeros(n)
        self.landed = np.ones(n, dtype=bool)
        self.ground_since = np.zeros(n)
        self.time = 0.0
        # Velocity response per vehicle (set_response); the delay line holds past targets.
        self.rate = rate
        self._delay_len = int(np.ceil(0.5 * rate)) + 2
        self._line_v = np.zeros((self._delay_len, n, 3))
        self._line_a = np.zeros((self._delay_len, n, 3))
        self._line_k = 0
        self.delay_steps = np.zeros(n, dtype=np.int64)
        self.shaping_tau = np.zeros(n)
        self.fast_tau = np.zeros(n)
        self.fast_gain = np.zeros(n)
        self.slow_tau = np.ones(n)
        self.slow_gain = np.zeros(n)
        self.ff_gain = np.zeros(n)
        self.accel_max = np.full(n, limits.acc_hor_max)  # identified; the parameter may only lower it
        self.z_tau = np.ones(n)
        self.z_gain = np.ones(n)
        self.loop = np.zeros(n, dtype=bool)  # loop-model vehicles
        self.loop_p = np.zeros(n)
        self.loop_i = np.zeros(n)
        self.loop_d = np.zeros(n)
        self.drag = np.zeros(n)
        self.thrust_tau = np.zeros(n)
        self.integ = np.zeros((n, 2))  # the loop's integrator
        self.thrust = np.zeros((n, 2))  # the loop's achieved thrust acceleration
        self.shaped = np.zeros((n, 2))  # the shaped horizontal target
        self.fast = np.zeros((n, 2))  # fast-mode velocity; self.vel[:, :2] = fast + slow
        self.slow = np.zeros((n, 2))
        self.responses: list[Response] = [IDEAL] * n
        for i in range(n):
            self.set_response(i, IDEAL)

    def set_response(self, i: int, r: Response) -> None:
        """Vehicle ``i`` follows response profile ``r`` (its acceleration limit included)."""
        self.responses[i] = r
        self.delay_steps[i] = min(int(round(r.delay * self.rate)), self._delay_len - 1)
        self.shaping_tau[i] = r.shaping_tau
        self.fast_tau[i] = r.fast_tau
        self.fast_gain[i] = r.fast_gain
        self.slow_tau[i] = r.slow_tau
        self.slow_gain[i] = r.slow_gain
        self.ff_gain[i] = r.ff_gain
        self.accel_max[i] = r.accel_max
        self.z_tau[i] = r.z_tau
        self.z_gain[i] = r.z_gain
        self.loop[i] = r.loop_p > 0.0
        self.loop_p[i], self.loop_i[i], self.loop_d[i] = r.loop_p, r.loop_i, r.loop_d
        self.drag[i], self.thrust_tau[i] = r.drag, r.thrust_tau
        self._any_loop, self._all_loop = bool(self.loop.any()), bool(self.loop.all())
        self._factors_dt = math.nan  # the discrete factors depend on the taus just changed

    def _factors(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Discrete factors of the shaping lag, the thrust lag and the slow mode for step ``dt``
        (one value per vehicle), kept until ``dt`` or a response changes."""
        if dt != self._factors_dt:
            self._factors_dt = dt
            self._factor_cache = (
                np.where(self.shaping_tau > 1e-6, 1.0 - np.exp(-dt / np.maximum(self.shaping_tau, 1e-6)), 1.0),
                np.where(self.thrust_tau > 1e-6, 1.0 - np.exp(-dt / np.maximum(self.thrust_tau, 1e-6)), 1.0),
                1.0 - np.exp(-dt / self.slow_tau))
        return self._factor_cache

    def reset(self, i: int) -> None:
        """Put vehicle ``i`` back on the ground at its origin, disarmed (reboot)."""
        for arr in (self.pos, self.vel, self.acc, self.pos_sp, self.vel_sp, self.acc_sp, self.shaped, self.fast,
                    self.slow, self.integ, self.thrust):
            arr[i] = 0.0
        self._line_v[:, i] = 0.0
        self._line_a[:, i] = 0.0
        self.axis_mode[i] = AXIS_HOLD
        self.yaw[i] = self.yaw_rate[i] = self.yaw_sp[i] = self.yaw_rate_sp[i] = 0.0
        self.yaw_mode[i] = YAW_HOLD
        self.armed[i] = False
        self.landed[i] = True
        self.ground_since[i] = self.time

    def set_armed(self, i: int, armed: bool) -> None:
        self.armed[i] = armed
        if armed:
            self.armed_at[i] = self.time

    def step(self, dt: float) -> None:
        """Advance every vehicle by ``dt`` seconds of simulated time."""
        lim = self.limits
        pos, vel = self.pos, self.vel
        mode = self.axis_mode
        # Velocity target per axis.
        p_gain = np.array([lim.xy_p, lim.xy_p, lim.z_p])
        v_target = np.where(mode == AXIS_POSITION, p_gain * (self.pos_sp - pos) + self.vel_sp, 0.0)
        v_target = np.where(mode == AXIS_VELOCITY, self.vel_sp, v_target)
        v_target[:, :2] -= np.where(mode[:, :2] == AXIS_ACCEL, 0.0, self.vel_bias[:, :2])
        # Speed limits: horizontal norm, vertical asymmetric (NED: negative z is up).
        h = np.hypot(v_target[:, 0], v_target[:, 1])
        scale = np.minimum(1.0, self.xy_vel_max / np.maximum(h, 1e-9))
        v_target[:, 0] *= scale
        v_target[:, 1] *= scale
        v_target[:, 2] = _clip(v_target[:, 2], -self.z_vel_max_up, self.z_vel_max_dn)
        # Inner loop. Offboard velocity setpoints, what was identified on the real autopilots,
        # follow the vehicle's response profile after its delay; the autopilot's own position
        # modes (hold, land, takeoff), which were not identified, keep a plain first-order loop.
        ff = np.where((mode == AXIS_VELOCITY) | (mode == AXIS_ACCEL), self.acc_sp, 0.0)
        v_del, ff_del = self._delayed(v_target, ff)
        accel_only = mode == AXIS_ACCEL
        ident = mode == AXIS_VELOCITY
        ident_h = ident[:, 0] & ident[:, 1]
        # Each model is computed only if some vehicle flies it: at --time-scale 4 with 28
        # vehicles the mock steps 800 times a wall second, on a core it shares.
        k_sh, k_th, k_slow = self._factors(dt)
        self.shaped += (v_del[:, :2] - self.shaped) * k_sh[:, None]
        any_loop, all_loop = self._any_loop, self._all_loop
        err = v_del[:, :2] - vel[:, :2]
        if all_loop:
            a_fast = d_slow = np.zeros((self.n, 2))
        else:
            a_fast = (self.fast_gain[:, None] * self.shaped - self.fast) / self.fast_tau[:, None] \
                + self.ff_gain[:, None] * ff_del[:, :2]
            a_fast = _limit_norm(a_fast, np.minimum(self.accel_max, self.acc_hor_max))
            d_slow = (self.slow_gain[:, None] * self.shaped - self.slow) * k_slow[:, None]
        if any_loop:
            # The loop model: PID on the delayed target, thrust lag, drag on the velocity flown.
            cmd = self.loop_p[:, None] * err + self.integ + self.ff_gain[:, None] * ff_del[:, :2] \
                - self.loop_d[:, None] * self.thrust
            cmd = _limit_norm(cmd, np.minimum(self.accel_max, self.acc_hor_max))
            thrust = self.thrust + (cmd - self.thrust) * k_th[:, None]
            a_loop = thrust - self.drag[:, None] * vel[:, :2]
        else:
            thrust = a_loop = np.zeros((self.n, 2))
        a = (v_target - vel) / PLAIN_TAU + ff
        a[:, :2] = _limit_norm(a[:, :2], self.acc_hor_max)
        a[ident_h, :2] = np.where(self.loop[:, None], a_loop, a_fast + d_slow / dt)[ident_h]
        a_z = (self.z_gain * v_del[:, 2] - vel[:, 2]) / self.z_tau + ff_del[:, 2]
        a[:, 2] = np.where(ident[:, 2], a_z, a[:, 2])
        a = np.where(accel_only, ff, a)
        a[:, 2] = _clip(a[:, 2], -lim.acc_up_max, lim.acc_down_max)
        # No lift: disarmed, spooling up, or landed and not asked to climb.
        spooling = (self.time - self.armed_at) < lim.spool_up_s
        wants_up = a[:, 2] < -0.05
        grounded = ~self.armed | (self.landed & (spooling | ~wants_up))
        airborne_unpowered = ~self.armed & (pos[:, 2] < 0.0)
        a[grounded] = 0.0
        a[airborne_unpowered] = (0.0, 0.0, GRAVITY)  # disarmed in the air: it falls
        vel += a * dt
        vel[grounded & ~airborne_unpowered] = 0.0
        # The modes follow the velocity actually flown; outside identified flight they restart
        # from it, so entering velocity control is continuous.
        follow = ident_h & ~grounded
        self.slow = np.where(follow[:, None], self.slow + d_slow, 0.0)
        self.fast = vel[:, :2] - self.slow
        self.shaped = np.where(follow[:, None], self.shaped, vel[:, :2])
        # Outside it, the loop restarts as if flying steadily at the velocity flown.
        steady = self.drag[:, None] * vel[:, :2]
        self.integ = np.where(follow[:, None], self.integ + self.loop_i[:, None] * err * dt, steady)
        self.thrust = np.where(follow[:, None], thrust, steady)
        pos += vel * dt
        # Ground contact at z = 0 (the spawn ground level).
        below = pos[:, 2] >= 0.0
        pos[below, 2] = 0.0
        hit = below & (vel[:, 2] > 0.0)
        vel[hit] = 0.0
        self.acc = np.where(grounded[:, None], 0.0, a)
        # Takeoff: powered and off the ground.
        self.landed &= ~(self.armed & (pos[:, 2] < -0.05))
        # Land detection: on the ground, still, and not climbing, for land_detect_s.
        resting = below & (np.abs(vel).max(axis=1) < 0.1) & ~wants_up
        self.ground_since = np.where(resting, self.ground_since, self.time + dt)
        self.landed |= resting & (self.time + dt - self.ground_since >= lim.land_detect_s)
        # Yaw.
        err = (self.yaw_sp - self.yaw + np.pi) % (2 * np.pi) - np.pi
        rate = np.where(self.yaw_mode == YAW_ANGLE, 2.0 * err, 0.0)
        rate = np.where(self.yaw_mode == YAW_RATE, self.yaw_rate_sp, rate)
        rate = _clip(rate, -lim.yaw_rate_max, lim.yaw_rate_max)
        rate[~self.armed | self.landed] = 0.0
        self.yaw_rate = rate
        self.yaw = (self.yaw + rate * dt + np.pi) % (2 * np.pi) - np.pi
        self.time += dt

    def _delayed(self, v_target: np.ndarray, ff: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Push this step's targets into the delay line; read each vehicle's delayed ones."""
        k = self._line_k
        self._line_v[k] = v_target
        self._line_a[k] = ff
        self._line_k = (k + 1) % self._delay_len
        rows = (k - self.delay_steps) % self._delay_len
        cols = np.arange(self.n)
        return self._line_v[rows, cols], self._line_a[rows, cols]

    def attitude(self, i: int) -> tuple[float, float, float]:
        """(roll, pitch, yaw) radians implied by the horizontal acceleration (small-tilt)."""
        ax, ay = self.acc[i, 0], self.acc[i, 1]
        yaw = float(self.yaw[i])
        c, s = np.cos(yaw), np.sin(yaw)
        fwd, right = c * ax + s * ay, -s * ax + c * ay
        return float(np.arctan2(right, GRAVITY)), float(-np.arctan2(fwd, GRAVITY)), yaw
