"""Telemetry streams: what PX4 sends unasked, at which rate, and how each message is built.

Rates are PX4 SITL's defaults on the offboard ("onboard") link as measured on PX4 SITL (docs/autopilots.md):
about 400 messages per second per vehicle. That load is the point: a ground controller that
copes with the mock copes with SITL. ``LEAN`` is for big swarms where only positions matter.

Each stream has a next-due time in *simulated* seconds, so ``--time-scale`` speeds telemetry up
with everything else. Builders are plain functions of (vehicle, now) returning a pymavlink
message; the vehicle's codec packs and signs it.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mavlink

if TYPE_CHECKING:
    from mock_autopilot.autopilot import Vehicle

Builder = Callable[["Vehicle", float], "mavlink.MAVLink_message | None"]  # None: nothing to tell yet

# MAV_SYS_STATUS_SENSOR bits PX4 reports for a healthy SITL quad.
_SENSORS = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
    | mavlink.MAV_SYS_STATUS_AHRS
)
PREARM = mavlink.MAV_SYS_STATUS_PREARM_CHECK


def _euler_to_quat(roll: float, pitch: float, yaw: float) -> list[float]:
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]


def heartbeat(v: "Vehicle", now: float) -> mavlink.MAVLink_message:
    return mavlink.MAVLink_heartbeat_message(
        type=mavlink.MAV_TYPE_QUADROTOR,
        autopilot=v.AUTOPILOT,
        base_mode=v.base_mode(),
        custom_mode=v.mode,
        system_status=mavlink.MAV_STATE_ACTIVE if v.armed else mavlink.MAV_STATE_STANDBY,
        mavlink_version=3,
    )


def attitude(v: "Vehicle", now: float) -> mavlink.MAVLink_message:
    roll, pitch, yaw = v.physics.attitude(v.i)
    return mavlink.MAVLink_attitude_message(
        v.ms(now), roll, pitch, yaw, 0.0, 0.0, float(v.physics.yaw_rate[v.i])
    )


def attitude_quaternion(v: "Vehicle", now: float) -> mavlink.MAVLink_message:
    roll, pitch, yaw = v.physics.attitude(v.i)
    q = _euler_to_quat(roll, pitch, yaw)
    return mavlink.MAVLink_attitude_quaternion_message(
        v.ms(now), *q, 0.0, 0.0, float(v.physics.yaw_rate[v.i]), [0.0] * 4
    )


def global_position_int(v: "Vehicle", now: float) -> mavlink.MAVLink_message:
    lat, lon, alt = v.frames.lla(v.i)
    vel = v.frames.reported_velocity(v.i)
    hdg = int(math.degrees(float(v.physics.yaw[v.i])) % 360 * 100)
    return mavlink.MAVLink_global_position_int_message(
        v.ms(now),
        int(round(lat * 1e7)),
        int(round(lon * 1e7)),
        int(round(alt * 1000)),
        int(round((alt - v.home_lla[2]) * 1000)),
        int(round(vel[0] * 100)),
        int(round(vel[1] * 100)),
        int(round(vel[2] * 100)),
        hdg,
    )


def local_position_ned(v: "Vehicle", now: float) -> mavlink.MAVLink_message:
    p = v.physics.pos[v.i] + v.frames.noise[v.i]
    vel = v.frames.reported_velocity(v.i)
    return mavlink.MAVLink_local_position_ned_message(
        v.ms(now), float(p[0]), float(p[1]), float(p[2]), float(vel[0]), float(vel[1]), float(vel[2])
    )


def hil_state_quaternion(v: "Vehicle", now: float) -> mavlink.MAVLink_message | None:
    """The simulator's truth, as PX4 SIH fills it. Only a mock with an estimator error has one
    that differs from its estimate, so only its vehicles have this builder (``TRUTH_BUILDERS``)."""
    lat, lon, alt = v.frames.true_lla(v.i)
    vel, a = v.frames.true_velocity(v.i), v.physics.acc[v.i]
    q = _euler_to_quat(*v.physics.attitude(v.i))

    def cm(x: float) -> int:
        return int(max(-32767, min(32767, round(x * 100))))

    def mg(x: float) -> int:
        return int(max(-32767, min(32767, round(x / 9.80665 * 1000))))

    speed = min(65535, int(round(math.hypot(vel[0], vel[1]) * 100)))
    return mavlink.MAVLink_hil_state_quaternion_message(
        v.us(now), q, 0.0, 0.0, float(v.physics.yaw_rate[v.i]), int(round(lat * 1e7)), int(round(lon * 1e7)),
        int(round(alt * 1000)), cm(vel[0]), cm(vel[1]), cm(vel[2]), speed, speed, mg(a[0]), mg(a[1]), mg(a[2] - 9.80665))


def highres_imu(v: "Vehicle", now: float) -> mavlink.MAVLink_message:
    a = v.physics.acc[v.i]
    return mavlink.MAVLink_highres_imu_message(
        v.us(now), float(a[0]), float(a[1]), float(a[2]) - 9.80665, 0.0, 0.0,
        float(v.physics.yaw_rate[v.i]), 0.21, 0.0, 0.42, 1013.25, 0.0,
        float(v.frames.lla(v.i)[2]), 25.0, 0x1FFF, 0,
    )


def odometry(v: "Vehicle", now: float) -> mavlink.MAVLink_message:
    p = v.physics.pos[v.i] + v.frames.noise[v.i]
    vel = v.frames.reported_velocity(v.i)
    q = _euler_to_quat(*v.physics.attitude(v.i))
    nan21 = [math.nan] * 21
    return mavlink.MAVLink_odometry_message(
        v.us(now), mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD,
        float(p[0]), float(p[1]), float(p[2]), q,
        float(vel[0]), float(vel[1]), float(vel[2]), 0.0, 0.0, float(v.physics.yaw_rate[v.i]),
        nan21, nan21, 0, mavlink.MAV_ESTIMATOR_TYPE_AUTOPILOT, 100,
    )


def timesync(v: "Vehicle", now: float) -> mavlink.MAVLink_message:
    """PX4 asks the partner for its clock (tc1 = 0); replies are ignored by the mock."""
    return mavlink.MAVLink_timesync_message(0, v.ns(now))


def altitude(v: "Vehicle", now: float) -> mavlink.MAVLink_message:
    amsl = v.frames.lla(v.i)[2]
    local = -float(v.physics.pos[v.i, 2])
    rel = amsl - v.home_lla[2]
    return mavlink.MAVLink_altitude_message(v.us(now), amsl, amsl, local, rel, math.nan, local)


def distance_sensor(v: "Vehicle", now: float) -> mavlink.MAVLink_message:
    height_cm = int(max(0.0, -float(v.physics.pos[v.i, 2])) * 100)
    return mavlink.MAVLink_distance_sensor_message(
        v.ms(now), 10, 4000, min(height_cm + 10, 4000), mavlink.MAV_DISTANCE_SENSOR_LASER, 0,
        mavlink.MAV_SENSOR_ROTATION_PITCH_270, 0, 0.0, 0.0, [0.0] * 4, 0,
    )


def attitude_target(v: "Vehicle", now: float) -> mavlink.MAVLink_message:
    q = _euler_to_quat(*v.physics.attitude(v.i))
    thrust = 0.5 if v.armed else 0.0
    return mavlink.MAVLink_attitude_target_message(v.ms(now), 0, q, 0.0, 0.0, 0.0, thrust)


def position_target_local_ned(v: "Vehicle", now: float) -> mavlink.MAVLink_message:
    ph = v.physics
    i = v.i
    p, vel, acc = ph.pos_sp[i], ph.vel_sp[i], ph.acc_sp[i]
    return mavlink.MAVLink_position_target_local_ned_message(
        v.ms(now), mavlink.MAV_FRAME_LOCAL_NED, 0,
        float(p[0]), float(p[1]), float(p[2]), float(vel[0]), float(vel[1]), float(vel[2]),
        float(acc[0]), float(acc[1]), float(acc[2]), float(ph.yaw_sp[i]), float(ph.yaw_rate_sp[i]),
    )


def servo_output_raw(v: "Vehicle", now: float) -> mavlink.MAVLink_message:
    pwm = 1500 if v.armed else 900
    return mavlink.MAVLink_servo_output_raw_message(
        v.us(now) & 0xFFFFFFFF, 0, pwm, pwm, pwm, pwm, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0
    )


def vfr_hud(v: "Vehicle", now: float) -> mavlink.MAVLink_message:
    vel = v.frames.reported_velocity(v.i)
    speed = float(math.hypot(vel[0], vel[1]))
    heading = int(math.degrees(float(v.physics.yaw[v.i])) % 360)
    return mavlink.MAVLink_vfr_hud_message(
        speed, speed, heading, 50 if v.armed else 0, v.frames.lla(v.i)[2], -float(vel[2])
    )


def gps_raw_int(v: "Vehicle", now: float) -> mavlink.MAVLink_message:
    lat, lon, alt = v.frames.lla(v.i)
    vel = v.physics.vel[v.i]
    speed = math.hypot(vel[0], vel[1])
    cog = int(math.degrees(math.atan2(vel[1], vel[0])) % 360 * 100) if speed > 0.2 else 65535
    return mavlink.MAVLink_gps_raw_int_message(
        v.us(now), mavlink.GPS_FIX_TYPE_3D_FIX, int(round(lat * 1e7)), int(round(lon * 1e7)),
        int(round(alt * 1000)), 70, 110, int(speed * 100), cog, 14,
        int(round(alt * 1000)), 500, 800, 200, 0, 0,
    )


def extended_sys_state(v: "Vehicle", now: float) -> mavlink.MAVLink_message:
    return mavlink.MAVLink_extended_sys_state_message(mavlink.MAV_VTOL_STATE_UNDEFINED, v.landed_state())


def sys_status(v: "Vehicle", now: float) -> mavlink.MAVLink_message:
    present = _SENSORS | PREARM
    health = _SENSORS | (PREARM if v.ready(now) else 0)
    return mavlink.MAVLink_sys_status_message(
        present, present, health, 250, 16200, 1000 if v.armed else 50, v.battery_remaining(now), 0, 0, 0, 0, 0, 0, 0, 0, 0
    )


def home_position(v: "Vehicle", now: float) -> mavlink.MAVLink_message:
    lat, lon, alt = v.home_lla
    x, y, z = (float(c) for c in v.home_local)
    return mavlink.MAVLink_home_position_message(
        int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000)),
        x, y, z, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, v.us(now),
    )


def battery_status(v: "Vehicle", now: float) -> mavlink.MAVLink_message:
    cells = [4050] * 4 + [65535] * 6
    return mavlink.MAVLink_battery_status_message(
        0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, 2500, cells,
        1000 if v.armed else 50, -1, -1, v.battery_remaining(now), 0, mavlink.MAV_BATTERY_CHARGE_STATE_OK, [0] * 4, 0, 0,
    )


def estimator_status(v: "Vehicle", now: float) -> mavlink.MAVLink_message:
    flags = 0x3FF if v.ready(now) else 0x007
    return mavlink.MAVLink_estimator_status_message(v.us(now), flags, 0.1, 0.1, 0.1, 0.1, 0.0, 0.0, 0.7, 1.1)


def system_time(v: "Vehicle", now: float) -> mavlink.MAVLink_message:
    return mavlink.MAVLink_system_time_message(0, v.ms(now))


def vibration(v: "Vehicle", now: float) -> mavlink.MAVLink_message:
    return mavlink.MAVLink_vibration_message(v.us(now), 0.01, 0.01, 0.01, 0, 0, 0)


def gps_global_origin(v: "Vehicle", now: float) -> mavlink.MAVLink_message:
    lat, lon, alt = (float(c) for c in v.frames.spawn_lla[v.i])
    return mavlink.MAVLink_gps_global_origin_message(
        int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000)), v.us(now)
    )


_CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)


def autopilot_version(v: "Vehicle", now: float) -> mavlink.MAVLink_message:
    # 1.15.0 release, as PX4 encodes it: major<<24 | minor<<16 | patch<<8 | FIRMWARE_VERSION_TYPE_OFFICIAL.
    version = (1 << 24) | (15 << 16) | (0 << 8) | 255
    return mavlink.MAVLink_autopilot_version_message(
        _CAPABILITIES, version, version, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0x26AC, 0x0011,
        0x4D4F434B00000000 + v.sysid, [0] * 18,
    )


BUILDERS: dict[int, Builder] = {
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: heartbeat,
    mavlink.MAVLINK_MSG_ID_ATTITUDE: attitude,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: attitude_quaternion,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: global_position_int,
    mavlink.MAVLINK_MSG_ID_HIGHRES_IMU: highres_imu,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: local_position_ned,
    mavlink.MAVLINK_MSG_ID_ODOMETRY: odometry,
    mavlink.MAVLINK_MSG_ID_TIMESYNC: timesync,
    mavlink.MAVLINK_MSG_ID_ALTITUDE: altitude,
    mavlink.MAVLINK_MSG_ID_DISTANCE_SENSOR: distance_sensor,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET: attitude_target,
    mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: position_target_local_ned,
    mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: servo_output_raw,
    mavlink.MAVLINK_MSG_ID_VFR_HUD: vfr_hud,
    mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: gps_raw_int,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: extended_sys_state,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: sys_status,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: home_position,
    mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: battery_status,
    mavlink.MAVLINK_MSG_ID_ESTIMATOR_STATUS: estimator_status,
    mavlink.MAVLINK_MSG_ID_SYSTEM_TIME: system_time,
    mavlink.MAVLINK_MSG_ID_VIBRATION: vibration,
    mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: gps_global_origin,
    mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION: autopilot_version,
}
# On request only, and only from vehicles whose truth differs from their estimate.
TRUTH_BUILDERS: dict[int, Builder] = {mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION: hil_state_quaternion}

_M = mavlink
FULL: dict[int, float] = {
    _M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    _M.MAVLINK_MSG_ID_ATTITUDE: 100.0,
    _M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 50.0,
    _M.MAVLINK_MSG_ID_HIGHRES_IMU: 50.0,
    _M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 50.0,
    _M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 30.0,
    _M.MAVLINK_MSG_ID_ODOMETRY: 30.0,
    _M.MAVLINK_MSG_ID_TIMESYNC: 10.0,
    _M.MAVLINK_MSG_ID_ALTITUDE: 10.0,
    _M.MAVLINK_MSG_ID_DISTANCE_SENSOR: 10.0,
    _M.MAVLINK_MSG_ID_ATTITUDE_TARGET: 10.0,
    _M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: 10.0,
    _M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: 10.0,
    _M.MAVLINK_MSG_ID_VFR_HUD: 10.0,
    _M.MAVLINK_MSG_ID_GPS_RAW_INT: 8.0,
    _M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 5.0,
    _M.MAVLINK_MSG_ID_SYS_STATUS: 5.0,
    _M.MAVLINK_MSG_ID_HOME_POSITION: 1.0,
    _M.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    _M.MAVLINK_MSG_ID_ESTIMATOR_STATUS: 1.0,
    _M.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
    _M.MAVLINK_MSG_ID_VIBRATION: 1.0,
}
LEAN: dict[int, float] = {
    _M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    _M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 50.0,
    _M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 50.0,
}
PROFILES = {"full": FULL, "lean": LEAN}


class StreamSchedule:
    """Per-vehicle interval and next-due time of every stream (seconds, simulated)."""

    __slots__ = ("defaults", "interval", "due", "next_due")

    def __init__(self, defaults: dict[int, float], *, start: float, phase: float) -> None:
        self.defaults = defaults
        self.interval: dict[int, float] = {}
        self.due: dict[int, float] = {}
        for msgid, rate in defaults.items():
            period = 1.0 / rate
            self.interval[msgid] = period
            # Spread vehicles and streams over the period so 200 vehicles do not burst together.
            self.due[msgid] = start + ((phase + msgid * 0.618) % 1.0) * period
        self.next_due = min(self.due.values(), default=math.inf)

    def set_interval(self, msgid: int, interval_us: float, now: float) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL semantics: -1 off, 0 default, else microseconds."""
        if interval_us < 0:
            self.interval.pop(msgid, None)
            self.due.pop(msgid, None)
        else:
            if interval_us == 0:
                rate = self.defaults.get(msgid)
                if rate is None:
                    self.interval.pop(msgid, None)
                    self.due.pop(msgid, None)
                    self.next_due = min(self.due.values(), default=math.inf)
                    return
                period = 1.0 / rate
            else:
                period = interval_us / 1e6
            self.interval[msgid] = period
            self.due[msgid] = now
        self.next_due = min(self.due.values(), default=math.inf)

    def interval_us(self, msgid: int) -> int:
        period = self.interval.get(msgid)
        return -1 if period is None else int(round(period * 1e6))

    def pop_due(self, now: float) -> list[int]:
        """Message ids due at ``now``; a stream that fell behind catches up by at most 3."""
        if now < self.next_due:
            return []
        out: list[int] = []
        due = self.due
        for msgid, t in due.items():
            if now >= t:
                period = self.interval[msgid]
                n = 0
                while now >= t and n < 3:
                    out.append(msgid)
                    t += period
                    n += 1
                due[msgid] = t if t > now else now + period
        self.next_due = min(due.values(), default=math.inf)
        return out
