"""ArduCopter GUIDED targets: how SET_POSITION_TARGET_LOCAL_NED is read, and how the stored
target lives on until the next one replaces it.

Why this is not PX4's setpoint parsing (:mod:`mock_autopilot.setpoints`): ArduCopter reads
the type_mask per *group* (any ignore bit of x/y/z ignores all three), picks one of four
controllers from which groups are given, and its controllers keep moving the stored target
between messages. Measured on ArduCopter SITL (V4.7.0-dev), hovering, one message then
silence (all times simulated):

- velocity 1 m/s + acceleration 1 m/s², LOCAL_NED: the target velocity grows 1 + t (1.97
  at 1 s, 3.97 at 3 s) and is zeroed 3.05 s after the message (GUID_TIMEOUT 3 s); the
  vehicle peaked at 4.07 m/s and went 12.2 m, where the same velocity alone went 3.0 m.
- a 10 Hz stream of velocity + acceleration that stops: the target is reset by every
  message, then grows from the last one until the timeout.
- position + velocity: the target position moves on at the target velocity (15.09 ->
  18.06 m in 3 s), then stops there at the timeout.
- acceleration only: the vehicle accelerates until the timeout, then brakes.
- a velocity mask with only the vz ignore bit set: the whole velocity is ignored; with
  position ignored too the message is invalid and the vehicle stops (holds).
- GUID_TIMEOUT 1 s: zeroed 1.0-1.1 s after the message.
- BODY frames rotate velocity/acceleration by the current yaw; with yaw and yaw rate
  ignored the vehicle turns to face its direction of travel.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from mock_autopilot.physics import (
    AXIS_ACCEL,
    AXIS_POSITION,
    AXIS_VELOCITY,
    YAW_ANGLE,
    YAW_HOLD,
    YAW_RATE,
    SwarmPhysics,
)

__all__ = ["LOOK_AHEAD_SPEED", "GuidedTarget", "look_ahead_yaw", "parse"]

M = mavlink
POS_IGNORE = 0b111  # MAVLINK_SET_POS_TYPE_MASK_POS_IGNORE: any of the three bits
VEL_IGNORE = 0b111 << 3
ACC_IGNORE = 0b111 << 6
FORCE_SET = 1 << 9
YAW_IGNORE = 1 << 10
YAW_RATE_IGNORE = 1 << 11
BODY = {M.MAV_FRAME_BODY_NED, M.MAV_FRAME_BODY_OFFSET_NED}
OFFSET = {M.MAV_FRAME_LOCAL_OFFSET_NED, M.MAV_FRAME_BODY_NED, M.MAV_FRAME_BODY_OFFSET_NED}
FRAMES = {M.MAV_FRAME_LOCAL_NED} | OFFSET
LOOK_AHEAD_SPEED = 0.5  # m/s: slower than this, a look-ahead yaw keeps its heading
SANE_LIMIT = 1e3  # m/s or m/s²: ArduPilot's sane_vel_or_acc_vector bound


@dataclass
class GuidedTarget:
    """One stored target in the vehicle's local NED frame (metres, m/s, m/s², radians)."""

    kind: str  # "posvelaccel" | "velaccel" | "accel" | "pos"
    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray
    yaw_mode: int  # YAW_ANGLE, YAW_RATE, or YAW_HOLD meaning "face the direction of travel"
    yaw: float
    yaw_rate: float
    expired: bool = False

    def advance(self, dt: float) -> None:
        """What ModeGuided's controllers do to the stored target every loop until replaced."""
        if self.expired or self.kind not in ("posvelaccel", "velaccel"):
            return
        if self.kind == "posvelaccel":
            self.pos += self.vel * dt + 0.5 * self.acc * dt * dt
        self.vel += self.acc * dt

    def expire(self) -> None:
        """GUID_TIMEOUT without a new message: velocity and acceleration zeroed, position kept."""
        self.expired = True
        self.vel[:] = 0.0
        self.acc[:] = 0.0
        if self.yaw_mode == YAW_RATE:
            self.yaw_mode, self.yaw_rate = YAW_HOLD, 0.0

    @property
    def times_out(self) -> bool:
        return self.kind != "pos" and not self.expired

    def apply(self, physics: SwarmPhysics, i: int) -> None:
        """Write the target into vehicle ``i``'s inner-loop command rows."""
        if self.kind in ("posvelaccel", "pos"):
            physics.axis_mode[i] = AXIS_POSITION
        elif self.kind == "accel" and not self.expired:
            physics.axis_mode[i] = AXIS_ACCEL
        else:  # velaccel, or an expired accel target braking to rest
            physics.axis_mode[i] = AXIS_VELOCITY
        physics.pos_sp[i] = self.pos
        physics.vel_sp[i] = self.vel
        physics.acc_sp[i] = self.acc
        if self.yaw_mode == YAW_ANGLE:
            physics.yaw_mode[i], physics.yaw_sp[i] = YAW_ANGLE, self.yaw
        elif self.yaw_mode == YAW_RATE:
            physics.yaw_mode[i], physics.yaw_rate_sp[i] = YAW_RATE, self.yaw_rate
        else:
            look_ahead_yaw(physics, i)


def look_ahead_yaw(physics: SwarmPhysics, i: int) -> None:
    """Turn to face the horizontal velocity when moving; keep the heading when slow."""
    vx, vy = float(physics.vel[i, 0]), float(physics.vel[i, 1])
    if math.hypot(vx, vy) > LOOK_AHEAD_SPEED:
        physics.yaw_mode[i], physics.yaw_sp[i] = YAW_ANGLE, math.atan2(vy, vx)
    elif physics.yaw_mode[i] == YAW_RATE:
        physics.yaw_mode[i] = YAW_HOLD


def _vector(values: tuple[float, float, float]) -> np.ndarray | None:
    v = np.array(values, dtype=float)
    if not np.all(np.isfinite(v)) or np.any(np.abs(v) > SANE_LIMIT):
        return None
    return v


def parse(msg: mavlink.MAVLink_message, physics: SwarmPhysics, i: int) -> GuidedTarget | None:
    """The target ArduCopter stores for vehicle ``i``; ``None`` means "input is not valid so stop".

    Where ArduCopter would take a non-finite position or acceleration at face value the mock
    refuses it instead, so that one hostile message cannot poison the shared physics.
    """
    frame, mask = msg.coordinate_frame, msg.type_mask
    if frame not in FRAMES:
        return None
    pos_ignore, vel_ignore, acc_ignore = bool(mask & POS_IGNORE), bool(mask & VEL_IGNORE), bool(mask & ACC_IGNORE)
    if mask & FORCE_SET and not acc_ignore:
        return None  # force inputs are not supported
    yaw_now = float(physics.yaw[i])
    c, s = math.cos(yaw_now), math.sin(yaw_now)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) if frame in BODY else None
    zero = np.zeros(3)
    pos = vel = acc = zero
    if not pos_ignore:
        p = _vector((msg.x, msg.y, msg.z))
        if p is None:
            return None
        pos = (rot @ p if rot is not None else p) + (physics.pos[i] if frame in OFFSET else 0.0)
    if not vel_ignore:
        v = _vector((msg.vx, msg.vy, msg.vz))
        if v is None:
            return None
        vel = rot @ v if rot is not None else v
    if not acc_ignore:
        a = _vector((msg.afx, msg.afy, msg.afz))
        if a is None:
            return None
        acc = rot @ a if rot is not None else a
    if not pos_ignore and not vel_ignore:
        kind = "posvelaccel"
    elif not vel_ignore:
        kind = "velaccel"
    elif not acc_ignore and pos_ignore:
        kind = "accel"
    elif not pos_ignore and acc_ignore:
        kind = "pos"
    else:
        return None  # nothing given, or position with acceleration but no velocity
    yaw_mode, yaw, yaw_rate = YAW_HOLD, 0.0, 0.0
    if not mask & YAW_IGNORE and math.isfinite(msg.yaw):
        yaw_mode, yaw = YAW_ANGLE, float(msg.yaw) + (yaw_now if frame in BODY else 0.0)
    elif not mask & YAW_RATE_IGNORE and math.isfinite(msg.yaw_rate):
        yaw_mode, yaw_rate = YAW_RATE, float(msg.yaw_rate)
    return GuidedTarget(kind, np.array(pos, dtype=float), np.array(vel, dtype=float), np.array(acc, dtype=float),
                        yaw_mode, yaw, yaw_rate)
