"""The ArduCopter personality: the rules in which ArduCopter SITL differs from PX4.

Why a subclass of the PX4 :class:`~mock_autopilot.autopilot.Vehicle`: physics, frames,
parameters, message intervals, timesync and the sans-I/O shape are common MAVLink; what
differs is a handful of rules, each a method here. Measured behaviour is in docs/autopilots.md
(ArduCopter section); the rest follows ArduCopter's sources and the ArduPilot dev wiki
("Copter Commands in Guided Mode"):

- HEARTBEAT autopilot 3 (ARDUPILOTMEGA); custom_mode is the flat Copter mode number.
- Silent but for HEARTBEAT and TIMESYNC until a ground station asks for streams
  (SET_MESSAGE_INTERVAL per message, or REQUEST_DATA_STREAM per group).
- GUIDED, LOITER, BRAKE and RTL need a position estimate, but ``Copter::set_mode`` skips
  its checks while disarmed: GUIDED is accepted from boot and *arming* in it is refused
  ("Arm: Need Position Estimate") until the estimate is there. Armed, a switch into one of
  them without position answers MAV_RESULT_FAILED.
- MAV_CMD_NAV_TAKEOFF (param7: metres above home) only in GUIDED, armed, on the ground;
  velocity setpoints alone never lift it (``auto_armed`` is set only by the takeoff).
- SET_POSITION_TARGET_LOCAL_NED is obeyed only in GUIDED, read the ArduCopter way
  (:mod:`mock_autopilot.guided`): the stored target keeps integrating its acceleration
  (and a position target its velocity) until the next message or GUID_TIMEOUT (3 s), which
  zeroes velocity and acceleration; the vehicle then stops, still in GUIDED. No PX4-style
  offboard-loss failsafe.
- Auto-disarm DISARM_DELAY (10 s) after arming without taking off, or on landing; LAND
  disarms once landed.
"""
from __future__ import annotations

import math
from enum import IntEnum

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from mock_autopilot import ardupilot_streams, guided
from mock_autopilot.autopilot import ACCEPTED, FORCE_MAGIC, UNSUPPORTED, BootTiming, Vehicle, _int
from mock_autopilot.params import FLOAT, ParamStore
from mock_autopilot.physics import AXIS_HOLD, AXIS_POSITION, AXIS_VELOCITY

M = mavlink
FAILED = M.MAV_RESULT_FAILED
PREARM_REPORT_S = 30.0  # ArduCopter reports a failing pre-arm check this often while disarmed


class CopterMode(IntEnum):
    """ArduCopter's Mode::Number (HEARTBEAT.custom_mode)."""

    STABILIZE = 0
    ACRO = 1
    ALT_HOLD = 2
    AUTO = 3
    GUIDED = 4
    LOITER = 5
    RTL = 6
    CIRCLE = 7
    LAND = 9
    POSHOLD = 16
    BRAKE = 17


NEEDS_POSITION = {CopterMode.GUIDED, CopterMode.LOITER, CopterMode.BRAKE, CopterMode.RTL, CopterMode.POSHOLD}
SUPPORTED = NEEDS_POSITION | {CopterMode.STABILIZE, CopterMode.ALT_HOLD, CopterMode.LAND}
ARMABLE = {CopterMode.STABILIZE, CopterMode.ALT_HOLD, CopterMode.LOITER, CopterMode.GUIDED, CopterMode.POSHOLD}
_GUIDED_FLAG_MODES = {CopterMode.AUTO, CopterMode.RTL, CopterMode.LOITER, CopterMode.GUIDED, CopterMode.CIRCLE,
                      CopterMode.POSHOLD, CopterMode.BRAKE}

# Cold-start SITL took ~44 s to a usable position estimate (measured); the mock's default
# is shorter so that a demo does not sit idle, and tests shorten it further.
ARDUCOPTER_BOOT = BootTiming(telemetry=0.5, heartbeat=1.0, ready=10.0)

# Until asked, ArduPilot sends only these.
QUIET: dict[int, float] = {M.MAVLINK_MSG_ID_HEARTBEAT: 1.0, M.MAVLINK_MSG_ID_TIMESYNC: 1.0}


# ArduCopter defaults (cm, cm/s, cm/s² as ArduPilot keeps them). ArduPilot sends parameter
# values as plain float casts, not PX4's bytewise encoding, so all travel as REAL32 here.
PARAMS: dict[str, tuple[int, float | int]] = {
    "SYSID_THISMAV": (FLOAT, 1),
    "GUID_TIMEOUT": (FLOAT, 3.0),
    "DISARM_DELAY": (FLOAT, 10),
    "WPNAV_SPEED": (FLOAT, 1000.0),
    "WPNAV_SPEED_UP": (FLOAT, 250.0),
    "WPNAV_SPEED_DN": (FLOAT, 150.0),
    "WPNAV_ACCEL": (FLOAT, 250.0),
    "LAND_SPEED": (FLOAT, 50.0),
    "RTL_ALT": (FLOAT, 1500.0),
    "FS_GCS_ENABLE": (FLOAT, 0),
}


class ArduCopter(Vehicle):
    NAME = "ardupilot"
    AUTOPILOT = M.MAV_AUTOPILOT_ARDUPILOTMEGA
    BUILDERS = ardupilot_streams.BUILDERS
    HANDLERS = {**Vehicle.HANDLERS, M.MAVLINK_MSG_ID_SET_MODE: "_on_set_mode",
                M.MAVLINK_MSG_ID_REQUEST_DATA_STREAM: "_on_request_data_stream"}
    COMMANDS = dict(Vehicle.COMMANDS)

    @classmethod
    def default_params(cls, sysid: int) -> ParamStore:
        return ParamStore.defaults(sysid=sysid, table=PARAMS, sysid_param="SYSID_THISMAV")

    def power_on(self, now: float) -> None:
        super().power_on(now)
        self.mode = self.user_mode = int(CopterMode.STABILIZE)
        self.guided = "hold"  # GUIDED sub-mode: hold | takeoff | target
        self.target: guided.GuidedTarget | None = None
        self.target_t = now  # when the stored target was last advanced
        self.auto_armed = False  # set by NAV_TAKEOFF; without it setpoints do not lift off
        self.takeoff_z = 0.0
        self.readiness = ardupilot_streams.Readiness(self.boot.ready)
        self.next_prearm_report = now + PREARM_REPORT_S

    def apply_params(self) -> None:
        p, i, ph = self.params, self.i, self.physics
        ph.xy_vel_max[i] = p["WPNAV_SPEED"] / 100.0
        ph.acc_hor_max[i] = p["WPNAV_ACCEL"] / 100.0
        ph.z_vel_max_up[i] = p["WPNAV_SPEED_UP"] / 100.0
        ph.z_vel_max_dn[i] = p["WPNAV_SPEED_DN"] / 100.0

    # ---------------------------------------------------------------- state as reported

    @property
    def mode_name(self) -> str:
        try:
            return CopterMode(self.mode).name
        except ValueError:
            return str(self.mode)

    def base_mode(self) -> int:
        flags = (M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
                 | M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED)
        if self.mode in _GUIDED_FLAG_MODES:
            flags |= M.MAV_MODE_FLAG_GUIDED_ENABLED
        if self.armed:
            flags |= M.MAV_MODE_FLAG_SAFETY_ARMED
        return flags

    def landed_state(self) -> int:
        if self.landed:
            return M.MAV_LANDED_STATE_ON_GROUND
        if self.mode == CopterMode.LAND:
            return M.MAV_LANDED_STATE_LANDING
        if self.mode == CopterMode.GUIDED and self.guided == "takeoff":
            return M.MAV_LANDED_STATE_TAKEOFF
        return M.MAV_LANDED_STATE_IN_AIR

    # ---------------------------------------------------------------- periodic work

    def update(self, now: float) -> None:
        ph, i, p = self.physics, self.i, self.params
        armed, landed = self.armed, self.landed
        if self.listening(now):
            for text in self.readiness.texts(now - self.boot_time, float(self.home_lla[2])):
                self._statustext(M.MAV_SEVERITY_INFO, text)
            if not armed and now >= self.next_prearm_report:  # ArduCopter repeats it every 30 s
                self.next_prearm_report = now + PREARM_REPORT_S
                refusal = self.arm_refusal(now)
                if refusal is not None and now - self.boot_time >= PREARM_REPORT_S:
                    self._statustext(M.MAV_SEVERITY_CRITICAL, f"PreArm: {refusal}")
        if not landed:
            self.took_off = True
            self.landed_since = None
        elif self.landed_since is None:
            self.landed_since = now
        if armed and self.mode == CopterMode.GUIDED:
            if self.guided == "takeoff" and ph.pos[i, 2] <= self.takeoff_z + 0.05:
                self._hold_position(z=self.takeoff_z)
                self.guided = "hold"
            elif self.guided == "target" and self.target is not None:
                self._run_target(now)
        if armed and self.mode == CopterMode.RTL:
            d = self.home_local[:2] - ph.pos[i, :2]
            dist = float(np.hypot(*d))
            if dist < 1.0:
                self._land_here(p["LAND_SPEED"] / 100.0)
            else:
                ph.axis_mode[i, :2] = AXIS_VELOCITY
                ph.vel_sp[i, :2] = d / dist * min(5.0, dist)
                ph.acc_sp[i] = 0.0
        if armed and landed and self.landed_since is not None:
            if self.mode == CopterMode.LAND and self.took_off:
                self._disarm(now, reason="landed")
            elif now - max(self.landed_since, float(ph.armed_at[i])) >= p["DISARM_DELAY"] > 0:
                self._disarm(now, reason="auto disarm")

    def _run_target(self, now: float) -> None:
        """ModeGuided between messages: advance the stored target, or time it out."""
        target = self.target
        assert target is not None
        dt, self.target_t = now - self.target_t, now
        if target.times_out and now - self.sp_times[1] > max(float(self.params["GUID_TIMEOUT"]), 0.1):
            self.counters["guided_timeout"] += 1
            target.expire()
        else:
            target.advance(dt)
        target.apply(self.physics, self.i)

    # ---------------------------------------------------------------- mode machinery

    def _hold_xy(self) -> None:
        """Brake to the stopping point at WPNAV_ACCEL, then hold it."""
        ph, i = self.physics, self.i
        v = ph.vel[i, :2]
        brake = max(float(self.params["WPNAV_ACCEL"]) / 100.0, 0.5)
        ph.axis_mode[i, :2] = AXIS_POSITION
        ph.pos_sp[i, :2] = ph.pos[i, :2] + v * np.hypot(*v) / (2 * brake)
        ph.vel_sp[i, :2] = 0.0
        ph.acc_sp[i] = 0.0

    def _hold_position(self, z: float | None = None) -> None:
        ph, i = self.physics, self.i
        if self.landed and z is None:
            ph.axis_mode[i] = AXIS_HOLD
            return
        self._hold_xy()
        if z is None:
            vz = float(ph.vel[i, 2])
            z = min(float(ph.pos[i, 2]) + vz * abs(vz) / (2 * 2.5), 0.0)
        ph.axis_mode[i, 2] = AXIS_POSITION
        ph.pos_sp[i, 2] = z
        ph.vel_sp[i, 2] = 0.0

    def _enter(self, mode: int, now: float) -> None:
        self.mode = self.user_mode = int(mode)
        self.failsafe = None
        if mode == CopterMode.GUIDED:
            self.guided = "hold"
            self._hold_position()
        elif mode in (CopterMode.LOITER, CopterMode.BRAKE, CopterMode.POSHOLD):
            self._hold_position()
        elif mode == CopterMode.LAND:
            self._hold_xy()
            self._set_vertical_velocity(float(self.params["LAND_SPEED"]) / 100.0)
        elif mode == CopterMode.RTL:
            self._hold_position(z=float(self.physics.pos[self.i, 2]))
        else:
            self.physics.axis_mode[self.i] = AXIS_HOLD

    def _set_copter_mode(self, mode: int, now: float) -> int:
        if mode not in SUPPORTED:
            self._statustext(M.MAV_SEVERITY_WARNING, f"Mode change to {mode} failed: unsupported")
            return FAILED
        if mode in NEEDS_POSITION and self.armed and not self.ready(now):  # disarmed: no checks
            self.counters["mode_refused_no_position"] += 1
            self._statustext(M.MAV_SEVERITY_WARNING, f"Mode change to {CopterMode(mode).name} failed: requires position")
            return FAILED
        if mode != self.mode:  # Copter::set_mode: re-selecting the current mode re-initialises nothing
            self._enter(mode, now)
        return ACCEPTED

    def arm_refusal(self, now: float) -> str | None:
        """Why arming would fail now (None: it would arm): the boot and, in GUIDED etc., position."""
        return self.readiness.arm_refusal(now - self.boot_time, self.mode in NEEDS_POSITION)

    def _arm(self, now: float) -> None:
        ph, i = self.physics, self.i
        ph.set_armed(i, True)
        self.took_off = False
        self.auto_armed = False
        self.landed_since = now if self.landed else None
        if self.landed:  # ArduCopter also sets home where it arms
            self.home_local = ph.pos[i].copy()
            self.home_lla = self.frames.lla(i)
        self._statustext(M.MAV_SEVERITY_INFO, "Arming motors")

    # ---------------------------------------------------------------- inbound

    def _cmd_set_mode(self, p: tuple, now: float) -> tuple[int, list]:
        if not _int(p[0]) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return UNSUPPORTED, []
        return self._set_copter_mode(_int(p[1], -1), now), []

    def _on_set_mode(self, msg: mavlink.MAVLink_message, now: float) -> list[mavlink.MAVLink_message]:
        """The legacy SET_MODE message; ArduPilot acks it with command = the message id."""
        if not msg.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return [self._ack(msg, M.MAVLINK_MSG_ID_SET_MODE, UNSUPPORTED)]
        return [self._ack(msg, M.MAVLINK_MSG_ID_SET_MODE, self._set_copter_mode(int(msg.custom_mode), now))]

    def _cmd_arm(self, p: tuple, now: float) -> tuple[int, list]:
        force = _int(p[1]) == FORCE_MAGIC
        if p[0] >= 0.5:
            if self.armed:
                return ACCEPTED, []
            if not force:
                refusal = self.arm_refusal(now)
                if refusal is not None:
                    self._statustext(M.MAV_SEVERITY_CRITICAL, f"Arm: {refusal}")
                    return FAILED, []
                if self.mode not in ARMABLE:
                    self._statustext(M.MAV_SEVERITY_CRITICAL, "Arm: Mode not armable")
                    return FAILED, []
            self._arm(now)
            return ACCEPTED, []
        if not self.armed:
            return ACCEPTED, []
        if not self.landed and not force:
            self._statustext(M.MAV_SEVERITY_CRITICAL, "Disarm: vehicle is flying")
            return FAILED, []
        self._disarm(now, reason="external command", force=force)
        return ACCEPTED, []

    def _cmd_takeoff(self, p: tuple, now: float) -> tuple[int, list]:
        alt = p[6]
        if self.mode != CopterMode.GUIDED or not self.armed or not self.landed:
            return FAILED, []
        if not math.isfinite(alt) or alt <= 0.0:
            return FAILED, []
        self.takeoff_z = float(self.home_local[2]) - float(alt)  # param7: metres above home
        self.auto_armed = True
        self.guided = "takeoff"
        self._hold_xy()
        self._set_vertical_velocity(-float(self.params["WPNAV_SPEED_UP"]) / 100.0)
        return ACCEPTED, []

    def _cmd_land(self, p: tuple, now: float) -> tuple[int, list]:
        return self._set_copter_mode(CopterMode.LAND, now), []

    def _cmd_rtl(self, p: tuple, now: float) -> tuple[int, list]:
        if self.landed:
            return FAILED, []
        return self._set_copter_mode(CopterMode.RTL, now), []

    def _on_setpoint(self, msg: mavlink.MAVLink_message, now: float) -> list[mavlink.MAVLink_message]:
        if self.mode != CopterMode.GUIDED:
            self.counters["setpoint_not_guided"] += 1
            return []  # ArduCopter drops it silently outside GUIDED
        target = guided.parse(msg, self.physics, self.i)
        self.sp_times = (self.sp_times[1], now)
        if target is None:
            self.counters["invalid_setpoint"] += 1
            self.guided, self.target = "hold", None  # "input is not valid so stop"
            self._hold_position()
            return []
        self.counters["setpoints"] += 1
        self.counters[f"setpoint_{target.kind}"] += 1
        if not self.armed or (self.landed and not self.auto_armed):
            self.counters["setpoint_on_ground"] += 1
            return []
        self.guided, self.target, self.target_t = "target", target, now
        target.apply(self.physics, self.i)
        return []

    def _on_request_data_stream(self, msg: mavlink.MAVLink_message, now: float) -> list[mavlink.MAVLink_message]:
        ids = ardupilot_streams.GROUPS.get(msg.req_stream_id, ())
        on = msg.start_stop and msg.req_message_rate > 0
        for msgid in ids:
            self.schedule.set_interval(msgid, 1e6 / msg.req_message_rate if on else -1.0, now)
        return []
