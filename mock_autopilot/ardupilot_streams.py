"""What ArduCopter streams, and how its readiness shows on the wire while it boots.

Measured on ArduCopter SITL (V4.7.0-dev, cold start, simulated seconds since boot):
"ArduPilot Ready" 2.5 s; EKF3 initialised 4.5 s, aligned 5.9 s (EKF_STATUS_REPORT flags
0x400, then 0, then 0xa7 from 6.4 s); "GPS 1: detected u-blox" 9.8 s (SYS_STATUS gains the
GPS sensor bit; GPS_RAW_INT fix 1 with 3 satellites, fix 6 with 10 from 10.4 s); "EKF3 IMU0
origin set" and "Field Elevation Set" 20 s (GPS_GLOBAL_ORIGIN and HOME_POSITION appear);
SYS_STATUS AHRS bit 22.9 s; "EKF3 IMU0 is using GPS" 41.3 s with EKF flags 0x33f, the
position estimate. GUIDED is *accepted while disarmed* from boot (Copter::set_mode skips
its checks when disarmed); it is arming in GUIDED that waits for the position estimate
(accepted at 42.3 s; LOCAL_POSITION_NED only from 41.6 s, HOME_POSITION and
GPS_GLOBAL_ORIGIN only from the origin at 20 s; before: "Arm: System not initialised", "Arm: AHRS: waiting for home",
"Arm: Gyros inconsistent", "Arm: Need Position Estimate", and every 30 s "PreArm: Need
Position Estimate"). The pre-arm-check bit follows the current mode: 23.9 s in STABILIZE
(arming accepted at 24.2 s), 41.6 s in GUIDED. HEARTBEAT system_status BOOT, then
STANDBY, ACTIVE once flying. The mock keeps the order and the proportions, scaled to its own
``BootTiming.ready``.

Stream groups (REQUEST_DATA_STREAM, and ArduPilot's SRn_* rates) are ArduPilot's lists,
restricted to what the mock builds; SIMSTATE (the simulator's truth) and AHRS2 are in
EXTRA1, EKF_STATUS_REPORT in EXTRA3. A group request overrides earlier SET_MESSAGE_INTERVAL
rates of its members, as measured.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as apm
from pymavlink.dialects.v20 import common as mavlink

from mock_autopilot import streams

if TYPE_CHECKING:
    from mock_autopilot.autopilot import Vehicle

__all__ = ["BUILDERS", "GROUPS", "Readiness", "ekf_status_report", "ahrs2", "simstate"]

M = mavlink
EKF_UNINITIALISED = 0x400  # EKF_UNINITIALIZED
EKF_BEFORE_GPS = 0xA7  # attitude, velocities, vertical position, constant-position mode
EKF_USING_GPS = 0x33F  # ... and horizontal positions (relative, absolute) and their predictions
READY_S = 41.5  # real SITL, cold start: seconds until "EKF3 IMU0 is using GPS"
# (seconds on real SITL, step, status texts then): scaled by BootTiming.ready / READY_S.
TIMELINE: tuple[tuple[float, str, tuple[str, ...]], ...] = (
    (2.45, "init", ("ArduPilot Ready", "AHRS: DCM active")),
    (4.45, "ekf", ("EKF3 IMU0 initialised", "EKF3 IMU1 initialised", "AHRS: EKF3 active")),
    (5.85, "aligned", ("EKF3 IMU0 tilt alignment complete", "EKF3 IMU1 tilt alignment complete",
                       "EKF3 IMU0 MAG0 initial yaw alignment complete", "EKF3 IMU1 MAG0 initial yaw alignment complete")),
    (6.35, "ekf_att", ()),
    (9.75, "gps_detected", ("GPS 1: detected u-blox",)),
    (10.35, "gps_fix", ()),
    (19.95, "origin", ("EKF3 IMU0 origin set", "Field Elevation Set: {alt:.0f}m", "EKF3 IMU1 origin set")),
    (22.85, "ahrs", ()),
    (23.85, "prearm", ()),
    (READY_S, "gps", ("EKF3 IMU0 is using GPS", "EKF3 IMU1 is using GPS")),
)
# SYS_STATUS sensor words as real ArduCopter SITL reported them (present, enabled, health).
PRESENT_BOOT, PRESENT_GPS = 0x5371FC0F, 0x5371FC2F
ENABLED_BOOT, ENABLED_GPS, ENABLED_AHRS, ENABLED_ARMED = 0x53419C0F, 0x53419C2F, 0x53619C2F, 0x5361FC2F
HEALTH_BOOT, HEALTH_GPS, HEALTH_AHRS, HEALTH_PREARM, HEALTH_ARMED = (0x47519C0F, 0x47519C2F, 0x47719C2F,
                                                                     0x57719C2F, 0x5771FC2F)


class Readiness:
    """Where a booting ArduCopter is on its way to a position estimate; emits its status texts."""

    def __init__(self, ready_s: float) -> None:
        self.scale = ready_s / READY_S
        self.done: set[str] = set()

    def at(self, since_boot: float) -> set[str]:
        return {step for t, step, _texts in TIMELINE if since_boot >= t * self.scale}

    def texts(self, since_boot: float, field_alt: float) -> list[str]:
        """Status texts of the steps reached since the last call, in ArduCopter's words."""
        out: list[str] = []
        for t, step, texts in TIMELINE:
            if step not in self.done and since_boot >= t * self.scale:
                self.done.add(step)
                out += [text.format(alt=field_alt) for text in texts]
        return out

    def arm_refusal(self, since_boot: float, needs_position: bool) -> str | None:
        """ArduCopter's answer to an arming attempt at this point of its boot (None: it arms).

        As measured in GUIDED: "System not initialised", "AHRS: waiting for home" until the
        EKF origin, the simulated IMUs' "Gyros inconsistent" a little longer, then "Need
        Position Estimate" until it uses GPS. Modes without position arm after the pre-arm bit.
        """
        steps = self.at(since_boot)
        if "init" not in steps:
            return "System not initialised"
        if "origin" not in steps:
            return "AHRS: waiting for home"
        if needs_position and "gps" not in steps:
            return "Need Position Estimate" if "ahrs" in steps else "Gyros inconsistent"
        if "prearm" not in steps:
            return "Gyros inconsistent"
        return None


def _steps(v: "Vehicle", now: float) -> set[str]:
    return v.readiness.at(now - v.boot_time)  # type: ignore[attr-defined]


def sys_status(v: "Vehicle", now: float) -> mavlink.MAVLink_message:
    """The pre-arm-check bit follows the arming checks of the current mode (GUIDED: position)."""
    steps = _steps(v, now)
    present = PRESENT_GPS if "gps_detected" in steps else PRESENT_BOOT
    if v.armed:
        enabled, health = ENABLED_ARMED, HEALTH_ARMED
    elif "ahrs" in steps:
        can_arm = v.arm_refusal(now) is None  # type: ignore[attr-defined]
        enabled, health = ENABLED_AHRS, HEALTH_PREARM if can_arm else HEALTH_AHRS
    elif "gps_detected" in steps:
        enabled, health = ENABLED_GPS, HEALTH_GPS
    else:
        enabled, health = ENABLED_BOOT, HEALTH_BOOT
    return M.MAVLink_sys_status_message(present, enabled, health, 250 if v.armed else 0, 12600,
                                        1000 if v.armed else 0, v.battery_remaining(now), 0, 0, 0, 0, 0, 0, 0, 0, 0)


def gps_raw_int(v: "Vehicle", now: float) -> mavlink.MAVLink_message:
    lat, lon, alt = v.frames.lla(v.i)
    vel = v.physics.vel[v.i]
    speed = math.hypot(vel[0], vel[1])
    cog = int(math.degrees(math.atan2(vel[1], vel[0])) % 360 * 100) if speed > 0.2 else 0
    steps = _steps(v, now)
    fix, sats = ((M.GPS_FIX_TYPE_RTK_FIXED, 10) if "gps_fix" in steps
                 else (M.GPS_FIX_TYPE_NO_FIX, 3) if "gps_detected" in steps else (M.GPS_FIX_TYPE_NO_GPS, 0))
    return M.MAVLink_gps_raw_int_message(
        v.us(now), fix, int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000)),
        121, 200, int(speed * 100), cog, sats, int(round(alt * 1000)), 300, 300, 40, 0, 0)


def ekf_status_report(v: "Vehicle", now: float) -> mavlink.MAVLink_message:
    steps = _steps(v, now)
    flags = (EKF_USING_GPS if "gps" in steps else EKF_BEFORE_GPS if "ekf_att" in steps
             else 0 if "aligned" in steps else EKF_UNINITIALISED)
    return apm.MAVLink_ekf_status_report_message(flags, 0.02, 0.01, 0.01, 0.02, 0.0, 0.0)


def simstate(v: "Vehicle", now: float) -> mavlink.MAVLink_message:
    """The simulator's truth: attitude and position without the estimator's wander."""
    roll, pitch, yaw = v.physics.attitude(v.i)
    a = v.physics.acc[v.i]
    lat, lon, _alt = v.frames.true_lla(v.i)
    return apm.MAVLink_simstate_message(roll, pitch, yaw, float(a[0]), float(a[1]), float(a[2]) - 9.80665,
                                        0.0, 0.0, float(v.physics.yaw_rate[v.i]),
                                        int(round(lat * 1e7)), int(round(lon * 1e7)))


def ahrs2(v: "Vehicle", now: float) -> mavlink.MAVLink_message:
    roll, pitch, yaw = v.physics.attitude(v.i)
    lat, lon, alt = v.frames.lla(v.i)
    return apm.MAVLink_ahrs2_message(roll, pitch, yaw, alt, int(round(lat * 1e7)), int(round(lon * 1e7)))


def heartbeat(v: "Vehicle", now: float) -> mavlink.MAVLink_message:
    if now - v.boot_time < v.boot.heartbeat + 0.5:
        status = M.MAV_STATE_BOOT
    elif v.armed and not v.landed:
        status = M.MAV_STATE_ACTIVE
    else:
        status = M.MAV_STATE_STANDBY
    return M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, v.AUTOPILOT, v.base_mode(), v.mode, status, 3)


def _after(step: str, build: streams.Builder) -> streams.Builder:
    """``build`` once the boot has reached ``step``; before that the message is not sent at all."""
    def gated(v: "Vehicle", now: float) -> mavlink.MAVLink_message | None:
        return build(v, now) if step in _steps(v, now) else None
    return gated


BUILDERS: dict[int, streams.Builder] = {
    **streams.BUILDERS,
    # Measured: no local position before the estimate, no home or origin before the EKF origin.
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: _after("gps", streams.local_position_ned),
    M.MAVLINK_MSG_ID_HOME_POSITION: _after("origin", streams.home_position),
    M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: _after("origin", streams.gps_global_origin),
    M.MAVLINK_MSG_ID_HEARTBEAT: heartbeat,
    M.MAVLINK_MSG_ID_SYS_STATUS: sys_status,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: gps_raw_int,
    apm.MAVLINK_MSG_ID_EKF_STATUS_REPORT: ekf_status_report,
    apm.MAVLINK_MSG_ID_SIMSTATE: simstate,
    apm.MAVLINK_MSG_ID_AHRS2: ahrs2,
}

# REQUEST_DATA_STREAM groups (ArduPilot GCS_Common stream lists) restricted to BUILDERS.
GROUPS: dict[int, tuple[int, ...]] = {
    M.MAV_DATA_STREAM_RAW_SENSORS: (),
    M.MAV_DATA_STREAM_EXTENDED_STATUS: (M.MAVLINK_MSG_ID_SYS_STATUS, M.MAVLINK_MSG_ID_GPS_RAW_INT),
    M.MAV_DATA_STREAM_RC_CHANNELS: (M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW,),
    M.MAV_DATA_STREAM_POSITION: (M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED),
    M.MAV_DATA_STREAM_EXTRA1: (M.MAVLINK_MSG_ID_ATTITUDE, apm.MAVLINK_MSG_ID_SIMSTATE, apm.MAVLINK_MSG_ID_AHRS2),
    M.MAV_DATA_STREAM_EXTRA2: (M.MAVLINK_MSG_ID_VFR_HUD,),
    M.MAV_DATA_STREAM_EXTRA3: (M.MAVLINK_MSG_ID_SYSTEM_TIME, apm.MAVLINK_MSG_ID_EKF_STATUS_REPORT,
                               M.MAVLINK_MSG_ID_VIBRATION, M.MAVLINK_MSG_ID_BATTERY_STATUS),
}
GROUPS[M.MAV_DATA_STREAM_ALL] = tuple(m for ids in list(GROUPS.values()) for m in ids)
