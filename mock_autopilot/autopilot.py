"""One PX4-like vehicle on MAVLink 2, sans-I/O: messages and simulated time in, messages out.

The swarm owns sockets, codecs and the clock; a :class:`Vehicle` only decides what PX4 would
do. That keeps every rule here (boot timing, arming checks, offboard entry and loss, modes,
parameters, message intervals) testable without a socket and cheap enough for 200 vehicles.

Behaviour follows PX4 SITL as measured (docs/autopilots.md) where it says something, PX4 sources otherwise.
"""
from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from mock_autopilot import inbound, modes, setpoints, streams
from mock_autopilot.fence import FenceStore
from mock_autopilot.frames import Frames
from mock_autopilot.inbound import ACCEPTED, DENIED, FORCE_MAGIC, TEMP_REJECTED, UNSUPPORTED, _int
from mock_autopilot.modes import Main
from mock_autopilot.params import ParamStore
from mock_autopilot.physics import AXIS_HOLD, AXIS_POSITION, AXIS_VELOCITY, YAW_HOLD, SwarmPhysics

M = mavlink

# Offboard loss with COM_OBL_RC_ACT 0-2 and no RC: PX4 reports POSCTL but, lacking sticks,
# descends at this rate until it lands (measured on PX4 SITL).
NO_RC_DESCENT = 0.85
# Setpoints must arrive at least this often to count as a live offboard stream (PX4: >= 2 Hz).
SETPOINT_MAX_GAP = 0.5
UPDATE_PERIOD = 0.02  # how often (sim s) mode logic and failsafes are evaluated


@dataclass(frozen=True)
class BootTiming:
    """Seconds of simulated time after power-on; PX4 SITL defaults as measured.

    Tests shorten these; ``--time-scale`` shortens them in wall time.
    """

    telemetry: float = 0.6  # LOCAL_POSITION_NED and the other streams start
    heartbeat: float = 1.5  # first HEARTBEAT
    ready: float = 4.6  # pre-arm checks pass (SYS_STATUS PREARM bit), arming allowed


class Vehicle(inbound.Inbound):
    """PX4 behaviour for vehicle ``i`` of a :class:`SwarmPhysics`.

    Other firmwares subclass it (:mod:`mock_autopilot.ardupilot`): message and command
    handlers are looked up by name, so a subclass overrides a rule by defining the method.
    """

    NAME = "px4"
    AUTOPILOT = M.MAV_AUTOPILOT_PX4  # HEARTBEAT.autopilot
    BUILDERS: ClassVar[dict[int, streams.Builder]] = streams.BUILDERS  # what it can stream
    HANDLERS: ClassVar[dict[int, str]]  # msgid -> method name (filled in below the class)
    COMMANDS: ClassVar[dict[int, str]]  # MAV_CMD -> method name

    def __init__(
        self,
        i: int,
        *,
        sysid: int,
        physics: SwarmPhysics,
        frames: Frames,
        profile: dict[int, float] = streams.FULL,
        gcs_profile: dict[int, float] | None = None,
        boot: BootTiming = BootTiming(),
        params: ParamStore | None = None,
    ) -> None:
        self.i = i
        self.sysid = sysid
        self.compid = M.MAV_COMP_ID_AUTOPILOT1
        self.physics = physics
        self.frames = frames
        self.profile = profile
        self.gcs_profile = gcs_profile  # None: no ground-station link
        self.link = 0  # the link the message being handled came in on (0 offboard, 1 GCS)
        self.boot = boot
        self.params = params or self.default_params(sysid)
        self.fence = FenceStore()  # geofence uploaded over the mission protocol (mock_autopilot.fence)
        # Battery: full at boot, drained at battery_drain percent per mission second while armed
        # (0 = never; tests set it to make one vehicle run low).
        self.battery_drain = 0.0
        self._battery_used = 0.0
        self._battery_t: float | None = None
        self.counters: Counter[str] = Counter()
        self.power_on(physics.time)

    # ---------------------------------------------------------------- lifecycle

    @classmethod
    def default_params(cls, sysid: int) -> ParamStore:
        return ParamStore.defaults(sysid=sysid)

    def power_on(self, now: float) -> None:
        """Cold boot: state reset, parameters kept (they live in flash on PX4)."""
        self.physics.reset(self.i)
        self.apply_params()
        self.boot_time = now
        self.mode = modes.LOITER
        self.user_mode = modes.LOITER
        self.failsafe: str | None = None
        self.took_off = False
        self.landed_since: float | None = None
        self.sp_times: tuple[float, float] = (-math.inf, -math.inf)
        self.setpoint: setpoints.Setpoint | None = None
        self.home_local = np.zeros(3)
        self.home_lla = tuple(float(c) for c in self.frames.spawn_lla[self.i])
        phase = (self.i * 0.37) % 1.0
        profiles = [self.profile] if self.gcs_profile is None else [self.profile, self.gcs_profile]
        # One schedule per link: SET_MESSAGE_INTERVAL changes the link it arrives on (PX4 and ArduPilot alike).
        self.schedules = [streams.StreamSchedule(p, start=now + self.boot.telemetry, phase=phase) for p in profiles]
        hb = M.MAVLINK_MSG_ID_HEARTBEAT
        for schedule in self.schedules:
            if hb in schedule.due:
                schedule.due[hb] = now + self.boot.heartbeat
                schedule.next_due = min(schedule.due.values())
        self.next_update = now
        self.outbox: list[mavlink.MAVLink_message] = []
        self.reboot_requested = False

    def apply_params(self) -> None:
        p, i, ph = self.params, self.i, self.physics
        ph.xy_vel_max[i] = p["MPC_XY_VEL_MAX"]
        ph.acc_hor_max[i] = p["MPC_ACC_HOR_MAX"]
        ph.z_vel_max_up[i] = p["MPC_Z_VEL_MAX_UP"]
        ph.z_vel_max_dn[i] = p["MPC_Z_VEL_MAX_DN"]

    # ---------------------------------------------------------------- state helpers

    @property
    def schedule(self) -> streams.StreamSchedule:
        """The stream schedule of the link being served (the offboard link outside a handler)."""
        return self.schedules[self.link]

    @property
    def next_due(self) -> float:
        return min(s.next_due for s in self.schedules)

    @property
    def armed(self) -> bool:
        return bool(self.physics.armed[self.i])

    @property
    def landed(self) -> bool:
        return bool(self.physics.landed[self.i])

    @property
    def mode_name(self) -> str:
        return modes.mode_name(self.mode)

    def since_boot(self, now: float) -> float:
        return now - self.boot_time

    def ms(self, now: float) -> int:
        return int((now - self.boot_time) * 1000) & 0xFFFFFFFF

    def us(self, now: float) -> int:
        return int((now - self.boot_time) * 1e6)

    def ns(self, now: float) -> int:
        return int((now - self.boot_time) * 1e9)

    def ready(self, now: float) -> bool:
        return now - self.boot_time >= self.boot.ready

    def listening(self, now: float) -> bool:
        return now - self.boot_time >= self.boot.telemetry

    def base_mode(self) -> int:
        main, _sub = modes.split_custom_mode(self.mode)
        flags = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            flags |= M.MAV_MODE_FLAG_SAFETY_ARMED
        if main in (Main.AUTO, Main.OFFBOARD):
            flags |= M.MAV_MODE_FLAG_AUTO_ENABLED | M.MAV_MODE_FLAG_GUIDED_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
        elif main == Main.POSCTL:
            flags |= (
                M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
                | M.MAV_MODE_FLAG_GUIDED_ENABLED
                | M.MAV_MODE_FLAG_STABILIZE_ENABLED
            )
        return flags

    def landed_state(self) -> int:
        if self.landed:
            return M.MAV_LANDED_STATE_ON_GROUND
        if self.mode == modes.LAND or self.failsafe == "descend":
            return M.MAV_LANDED_STATE_LANDING
        if self.mode == modes.TAKEOFF:
            return M.MAV_LANDED_STATE_TAKEOFF
        return M.MAV_LANDED_STATE_IN_AIR

    def offboard_signal(self, now: float) -> bool:
        """True while setpoints stream at >= 2 Hz and the last is recent (PX4's entry rule)."""
        prev, last = self.sp_times
        return now - last <= SETPOINT_MAX_GAP and last - prev <= SETPOINT_MAX_GAP

    # ---------------------------------------------------------------- periodic work

    def poll(self, now: float) -> list[list[mavlink.MAVLink_message]]:
        """Everything due at ``now`` per link: mode logic, failsafes and telemetry.

        Status texts go out on every link, as both autopilots broadcast them.
        """
        if now >= self.next_update:
            self.update(now)
            self.next_update = now + UPDATE_PERIOD
        texts = self.outbox
        self.outbox = []
        builders = self.BUILDERS
        out: list[list[mavlink.MAVLink_message]] = []
        for schedule in self.schedules:
            msgs = list(texts)
            if now >= schedule.next_due:
                for msgid in schedule.pop_due(now):
                    msg = builders[msgid](self, now)
                    if msg is not None:  # a builder returns None for what the autopilot cannot tell yet
                        msgs.append(msg)
            out.append(msgs)
        return out

    def update(self, now: float) -> None:
        ph, i, p = self.physics, self.i, self.params
        armed, landed = self.armed, self.landed
        if not landed:
            self.took_off = True
            self.landed_since = None
        elif self.landed_since is None:
            self.landed_since = now
        # Offboard loss: COM_OF_LOSS_T without a setpoint while in OFFBOARD.
        if self.mode == modes.OFFBOARD and self.failsafe is None and armed:
            if now - self.sp_times[1] > p["COM_OF_LOSS_T"]:
                self._offboard_lost(now)
        elif self.failsafe == "descend" and self.offboard_signal(now) and armed:
            # The failsafe clears with its condition; the user's OFFBOARD resumes.
            self.failsafe = None
            self._enter(modes.OFFBOARD, now)
        # Mode-specific progress.
        if armed and self.mode == modes.TAKEOFF and not self.failsafe:
            target_z = self.home_local[2] - p["MIS_TAKEOFF_ALT"]
            if ph.pos[i, 2] <= target_z + 0.05:
                self._enter(modes.LOITER, now)
        if armed and self.mode == modes.RTL and not self.failsafe:
            d = self.home_local[:2] - ph.pos[i, :2]
            dist = float(np.hypot(*d))
            if dist < 1.0:
                self._land_here(p["MPC_LAND_SPEED"])
            else:
                ph.axis_mode[i, :2] = AXIS_VELOCITY
                ph.vel_sp[i, :2] = d / dist * min(5.0, dist)
                ph.acc_sp[i] = 0.0
        # Auto-disarm: after landing (COM_DISARM_LAND) or if never taking off (COM_DISARM_PRFLT).
        if armed and landed and self.landed_since is not None:
            if self.took_off and now - self.landed_since >= p["COM_DISARM_LAND"]:
                self._disarm(now, reason="landed")
            elif not self.took_off and now - ph.armed_at[i] >= p["COM_DISARM_PRFLT"] > 0:
                self._disarm(now, reason="preflight timeout")

    # ---------------------------------------------------------------- mode machinery

    def _statustext(self, severity: int, text: str) -> None:
        self.outbox.append(M.MAVLink_statustext_message(severity, text.encode()[:50], 0, 0))

    def _offboard_lost(self, now: float) -> None:
        action = int(self.params["COM_OBL_RC_ACT"])
        self.counters["offboard_loss"] += 1
        self._statustext(M.MAV_SEVERITY_WARNING, "Failsafe activated: no offboard")
        if action in (0, 1, 2):
            # Position/altitude/manual fallback with no RC: reported as POSCTL, descends.
            self.failsafe = "descend"
            self.mode = modes.POSCTL
            self._hold_xy()
            self._set_vertical_velocity(NO_RC_DESCENT)
        elif action == 3:
            self.failsafe = None
            self._enter(modes.RTL, now)
        elif action == 4:
            self.failsafe = None
            self._enter(modes.LAND, now)
        elif action == 5:
            self.failsafe = None
            self._enter(modes.LOITER, now)
        else:  # 6 terminate, 7 disarm: motors off
            self.failsafe = None
            self._disarm(now, reason="failsafe", force=True)

    def _hold_xy(self) -> None:
        """Brake horizontally to PX4's stopping point, then hold it."""
        ph, i = self.physics, self.i
        v = ph.vel[i, :2]
        brake = max(float(self.params["MPC_ACC_HOR"]), 0.5)
        ph.axis_mode[i, :2] = AXIS_POSITION
        ph.pos_sp[i, :2] = ph.pos[i, :2] + v * np.hypot(*v) / (2 * brake)
        ph.vel_sp[i, :2] = 0.0
        ph.acc_sp[i] = 0.0
        ph.yaw_mode[i] = YAW_HOLD

    def _set_vertical_velocity(self, vz: float) -> None:
        ph, i = self.physics, self.i
        ph.axis_mode[i, 2] = AXIS_VELOCITY
        ph.vel_sp[i, 2] = vz
        ph.acc_sp[i, 2] = 0.0

    def _land_here(self, speed: float) -> None:
        if self.physics.axis_mode[self.i, 2] != AXIS_VELOCITY or self.physics.vel_sp[self.i, 2] != speed:
            self._hold_xy()
            self._set_vertical_velocity(speed)

    def _enter(self, mode: int, now: float) -> None:
        """Switch mode and give the inner loop what that mode flies."""
        ph, i = self.physics, self.i
        self.mode = mode
        if mode == modes.OFFBOARD:
            self.user_mode = modes.OFFBOARD
            if self.setpoint is not None:
                setpoints.apply(self.setpoint, ph, i)
            return
        self.user_mode = mode
        self.failsafe = None
        if mode == modes.LOITER:
            self._hold_xy()
            ph.axis_mode[i, 2] = AXIS_POSITION
            vz = float(ph.vel[i, 2])
            stop_z = ph.pos[i, 2] + vz * abs(vz) / (2 * 3.0)  # brake at ~MPC_ACC_DOWN_MAX
            ph.pos_sp[i, 2] = min(stop_z, 0.0) if not self.landed else 0.0
            ph.vel_sp[i, 2] = 0.0
        elif mode == modes.LAND:
            self._hold_xy()
            self._set_vertical_velocity(float(self.params["MPC_LAND_SPEED"]))
        elif mode == modes.TAKEOFF:
            self._hold_xy()
            self._set_vertical_velocity(-float(self.params["MPC_TKO_SPEED"]))
        elif mode == modes.RTL:
            self._hold_xy()
            ph.axis_mode[i, 2] = AXIS_POSITION
            ph.pos_sp[i, 2] = ph.pos[i, 2]
        else:
            ph.axis_mode[i] = AXIS_HOLD

    def battery_remaining(self, now: float) -> int:
        """Percent left, as SYS_STATUS / BATTERY_STATUS report it."""
        if self._battery_t is not None and self.armed:
            self._battery_used += self.battery_drain * max(0.0, now - self._battery_t)
        self._battery_t = now
        return int(max(0.0, 100.0 - self._battery_used))

    def _arm(self, now: float) -> None:
        ph, i = self.physics, self.i
        ph.set_armed(i, True)
        self.took_off = False
        self.landed_since = now if self.landed else None
        if self.landed:
            # PX4 sets home where it arms.
            self.home_local = ph.pos[i].copy()
            self.home_lla = self.frames.lla(i)
        self._enter(self.mode, now)  # re-issue the mode's commands from the current state
        self._statustext(M.MAV_SEVERITY_INFO, "Armed by external command")

    def _disarm(self, now: float, *, reason: str, force: bool = False) -> None:
        self.physics.set_armed(self.i, False)
        self.counters[f"disarm_{reason.replace(' ', '_')}"] += 1
        self._statustext(M.MAV_SEVERITY_INFO, f"Disarmed ({reason})")
        if self.failsafe == "descend":
            # As measured: once disarmed the failsafe is over and the user's mode shows again.
            self.failsafe = None
            self.mode = self.user_mode
        self.physics.axis_mode[self.i] = AXIS_HOLD


__all__ = ["ACCEPTED", "DENIED", "FORCE_MAGIC", "TEMP_REJECTED", "UNSUPPORTED", "BootTiming", "Vehicle", "_int"]

Vehicle.HANDLERS = inbound.HANDLERS
Vehicle.COMMANDS = inbound.COMMANDS
