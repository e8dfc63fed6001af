"""SET_POSITION_TARGET_LOCAL_NED → per-axis commands for the physics inner loop.

PX4 reads the type_mask per axis: a position that is not ignored is tracked (velocity, if
given, as feed-forward); else a velocity (acceleration as feed-forward); else an
acceleration alone. Yaw and yaw rate are independent. NaN fields count as ignored, as in
PX4. Offset and body frames are resolved against the vehicle's pose *when the setpoint
arrives*, which is what PX4 does for MAV_FRAME_LOCAL_OFFSET_NED / BODY_NED.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from mock_autopilot.physics import (
    AXIS_ACCEL,
    AXIS_HOLD,
    AXIS_POSITION,
    AXIS_VELOCITY,
    YAW_ANGLE,
    YAW_HOLD,
    YAW_RATE,
    SwarmPhysics,
)

_POS_BITS = (1, 2, 4)
_VEL_BITS = (8, 16, 32)
_ACC_BITS = (64, 128, 256)
_YAW_IGNORE = 1024
_YAW_RATE_IGNORE = 2048

FRAMES = {
    mavlink.MAV_FRAME_LOCAL_NED,
    mavlink.MAV_FRAME_LOCAL_OFFSET_NED,
    mavlink.MAV_FRAME_BODY_NED,
    mavlink.MAV_FRAME_BODY_OFFSET_NED,
}


@dataclass(frozen=True)
class Setpoint:
    """A setpoint already resolved into the vehicle's local NED frame."""

    axis_mode: tuple[int, int, int]
    pos: tuple[float, float, float]
    vel: tuple[float, float, float]
    acc: tuple[float, float, float]
    yaw_mode: int
    yaw: float
    yaw_rate: float


def _given(mask: int, bit: int, value: float) -> bool:
    return not mask & bit and math.isfinite(value)


def parse(msg: mavlink.MAVLink_message, physics: SwarmPhysics, i: int) -> Setpoint | None:
    """Resolve one message for vehicle ``i``; ``None`` if it commands nothing PX4 would fly."""
    frame = msg.coordinate_frame
    if frame not in FRAMES:
        return None
    mask = msg.type_mask
    raw_p = (msg.x, msg.y, msg.z)
    raw_v = (msg.vx, msg.vy, msg.vz)
    raw_a = (msg.afx, msg.afy, msg.afz)
    pos_given = [_given(mask, b, x) for b, x in zip(_POS_BITS, raw_p)]
    vel_given = [_given(mask, b, x) for b, x in zip(_VEL_BITS, raw_v)]
    acc_given = [_given(mask, b, x) for b, x in zip(_ACC_BITS, raw_a)]
    if not any(pos_given) and not any(vel_given) and not any(acc_given):
        return None
    p = np.array([x if g else 0.0 for x, g in zip(raw_p, pos_given)])
    v = np.array([x if g else 0.0 for x, g in zip(raw_v, vel_given)])
    a = np.array([x if g else 0.0 for x, g in zip(raw_a, acc_given)])
    if frame in (mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED):
        yaw = float(physics.yaw[i])
        c, s = math.cos(yaw), math.sin(yaw)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        p, v, a = rot @ p, rot @ v, rot @ a
    if frame != mavlink.MAV_FRAME_LOCAL_NED:
        p = p + physics.pos[i]
    modes = []
    for k in range(3):
        if pos_given[k]:
            modes.append(AXIS_POSITION)
        elif vel_given[k]:
            modes.append(AXIS_VELOCITY)
        elif acc_given[k]:
            modes.append(AXIS_ACCEL)
        else:
            modes.append(AXIS_HOLD)
    if _given(mask, _YAW_IGNORE, msg.yaw):
        yaw_mode, yaw_sp, rate_sp = YAW_ANGLE, float(msg.yaw), 0.0
    elif _given(mask, _YAW_RATE_IGNORE, msg.yaw_rate):
        yaw_mode, yaw_sp, rate_sp = YAW_RATE, 0.0, float(msg.yaw_rate)
    else:
        yaw_mode, yaw_sp, rate_sp = YAW_HOLD, 0.0, 0.0
    return Setpoint(
        tuple(modes),  # type: ignore[arg-type]
        tuple(float(x) for x in p),  # type: ignore[arg-type]
        tuple(float(x) for x in v),  # type: ignore[arg-type]
        tuple(float(x) for x in a),  # type: ignore[arg-type]
        yaw_mode,
        yaw_sp,
        rate_sp,
    )


def apply(sp: Setpoint, physics: SwarmPhysics, i: int) -> None:
    """Write the setpoint into vehicle ``i``'s command rows."""
    physics.axis_mode[i] = sp.axis_mode
    physics.pos_sp[i] = sp.pos
    physics.vel_sp[i] = sp.vel
    physics.acc_sp[i] = sp.acc
    physics.yaw_mode[i] = sp.yaw_mode
    physics.yaw_sp[i] = sp.yaw
    physics.yaw_rate_sp[i] = sp.yaw_rate
