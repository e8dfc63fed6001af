"""Autopilot dialects: the one seam where PX4 and ArduPilot differ.

The flight asks for abstract modes (OFFBOARD, HOLD, LAND) and abstract streams; a dialect
turns them into DO_SET_MODE parameters, decodes HEARTBEAT.custom_mode back, and says which
message rates to request. Everything else (setpoints, arming, acks) is common MAVLink.

PX4 packs its mode into custom_mode as ``main << 16 | sub << 24`` (px4_custom_mode.h);
DO_SET_MODE takes (MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub), as MAVSDK sends it.
ArduCopter's custom_mode is a flat number (GUIDED 4, LOITER 5, LAND 9, BRAKE 17) and it
needs MAV_CMD_NAV_TAKEOFF before velocity setpoints lift it off the ground.

The flags below are the sequencing differences the flight honours (ground.py):
``setpoints_before_offboard`` (PX4 refuses OFFBOARD without a live stream; ArduCopter drops
setpoints outside GUIDED and a velocity target would cut its takeoff short, so it gets none
until it has climbed), ``retry_offboard`` (ArduCopter refuses GUIDED with MAV_RESULT_FAILED
until its position estimate is good, which can lag the pre-arm bit: keep asking until the
ready timeout), ``needs_takeoff_command``.

Setpoints (:meth:`Dialect.wire_setpoint`) mean different things to the two autopilots. PX4
takes the acceleration as a feed-forward of the velocity it is given. ArduCopter's GUIDED
(``ModeGuided::velaccel_control_run`` -> ``AC_PosControl::input_vel_accel_xy``) treats
velocity + acceleration as a trajectory: it keeps integrating the acceleration into its
target velocity at 400 Hz until the next setpoint, or for GUID_TIMEOUT (3 s) if none comes.
Measured on ArduCopter 4.7 SITL (hovering, 20 Hz setpoints ``v = v_measured + u*dt``,
``a = u = 2 m/s^2``, speed clamped at 5 m/s): 6.17 m/s (6.41 at 5 Hz), because the
acceleration keeps pushing past the clamp; one setpoint ``v = 1, a = 1`` then silence reached
4.0 m/s after 3.5 s. Velocity alone loses the acceleration instead: the same ``v`` without
``a`` reached 0.86 m/s in 7.7 s (ArduCopter follows a velocity step with 63 % at 0.93 s,
90 % at 1.5 s, so ``u*dt`` ahead of the measured velocity yields ~u*dt/0.9 s). So ArduPilot
gets velocity only, led by the acceleration, ``v + a*velocity_lead_s``, clamped to the speed
limit (with a 0.9 s lead: 0 -> 4.4 m/s in 2.2 s, the 2 m/s^2 asked, peak 5.08 m/s at a 5 m/s
limit), and a stalled stream leaves a velocity, not an acceleration, being integrated.
"""
from __future__ import annotations

import enum
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

MODE_FLAG_CUSTOM = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED  # 1

# SET_POSITION_TARGET_LOCAL_NED.type_mask: ignore position (bits 0-2), yaw (10) and yaw rate
# (11); use velocity and acceleration (feed-forward). PX4 >= 1.13 takes this combination.
TYPE_MASK_VEL_ACCEL = 0b0000_1100_0000_0111  # 0x0C07 = 3079
# Velocity only (0x0DC7, as measured on PX4 SITL; docs/autopilots.md), for autopilots that reject accelerations.
TYPE_MASK_VEL = 0b0000_1101_1100_0111


class Mode(enum.Enum):
    OFFBOARD = "offboard"  # PX4 OFFBOARD / ArduPilot GUIDED: we fly it
    HOLD = "hold"  # PX4 AUTO.LOITER / ArduPilot BRAKE-then-LOITER: autopilot keeps position
    LAND = "land"
    TAKEOFF = "takeoff"
    POSCTL = "posctl"
    RTL = "rtl"
    OTHER = "other"


@dataclass(frozen=True, kw_only=True)
class Dialect(ABC):
    name: str
    autopilot: int
    modes: dict[Mode, int]  # Mode -> custom_mode value as the heartbeat reports it
    streams: dict[int, float] = field(default_factory=dict)  # msgid -> Hz; 0 = off
    type_mask: int = TYPE_MASK_VEL_ACCEL
    needs_takeoff_command: bool = False
    setpoints_before_offboard: bool = True
    retry_offboard: bool = False
    aliases: dict[int, Mode] = field(default_factory=dict)  # more custom_modes that mean a Mode
    # Seconds of acceleration folded into the velocity (0: the acceleration goes in its own
    # fields, as a feed-forward); only with a velocity-only type_mask.
    velocity_lead_s: float = 0.0

    def wire_setpoint(self, vel: tuple[float, float, float], acc: tuple[float, float, float],
                      max_speed: float = math.inf) -> tuple[int, tuple[float, float, float], tuple[float, float, float]]:
        """``(type_mask, velocity, acceleration)`` as this autopilot must get them for the
        flight's "fly ``vel``, accelerating at ``acc``"; the horizontal speed never exceeds
        ``max_speed`` (nor the speed already asked for, if that is higher)."""
        if self.velocity_lead_s <= 0.0:
            return self.type_mask, vel, acc
        lead = self.velocity_lead_s
        vn, ve = vel[0] + acc[0] * lead, vel[1] + acc[1] * lead
        limit = max(max_speed, math.hypot(vel[0], vel[1]))
        speed = math.hypot(vn, ve)
        if speed > limit:
            vn, ve = vn * limit / speed, ve * limit / speed
        return self.type_mask, (vn, ve, vel[2] + acc[2] * lead), (0.0, 0.0, 0.0)

    @abstractmethod
    def set_mode_params(self, mode: Mode) -> tuple[float, float, float]:
        """(param1, param2, param3) of MAV_CMD_DO_SET_MODE for ``mode``."""

    def mode_of(self, custom_mode: int) -> Mode:
        for mode, value in self.modes.items():
            if value == custom_mode:
                return mode
        return self.aliases.get(custom_mode, Mode.OTHER)


@dataclass(frozen=True, kw_only=True)
class Px4Dialect(Dialect):
    name: str = "px4"
    autopilot: int = mavlink.MAV_AUTOPILOT_PX4

    def set_mode_params(self, mode: Mode) -> tuple[float, float, float]:
        value = self.modes[mode]
        return float(MODE_FLAG_CUSTOM), float((value >> 16) & 0xFF), float((value >> 24) & 0xFF)

    def mode_of(self, custom_mode: int) -> Mode:
        main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        if main == 4 and sub == 0:  # AUTO with no sub-mode: PX4 reports it briefly, call it HOLD
            sub = 3
        return super().mode_of((main << 16) | (sub << 24))


def px4_mode(main: int, sub: int = 0) -> int:
    return (main << 16) | (sub << 24)


def _rate_plan(hz: dict[str, float]) -> dict[int, float]:
    return {getattr(mavlink, f"MAVLINK_MSG_ID_{name}"): rate for name, rate in hz.items()}


# PX4 streams ~400 datagrams/s per vehicle on its onboard link; keep what the loop uses.
PX4_OFF = ("ATTITUDE", "HIGHRES_IMU", "ATTITUDE_QUATERNION", "ODOMETRY", "ALTITUDE", "DISTANCE_SENSOR",
           "ATTITUDE_TARGET", "POSITION_TARGET_LOCAL_NED", "SERVO_OUTPUT_RAW", "VFR_HUD", "GPS_RAW_INT",
           "BATTERY_STATUS", "ESTIMATOR_STATUS", "SYSTEM_TIME", "VIBRATION", "ACTUATOR_CONTROL_TARGET",
           "SCALED_IMU", "SCALED_PRESSURE", "UTM_GLOBAL_POSITION", "PING", "OPEN_DRONE_ID_LOCATION")


def telemetry_plan(position_hz: float) -> dict[str, float]:
    # GPS_RAW_INT at 1 Hz: the fix a booting vehicle still waits for, shown to the operator.
    return {"LOCAL_POSITION_NED": position_hz, "GLOBAL_POSITION_INT": 2.0, "SYS_STATUS": 2.0,
            "EXTENDED_SYS_STATE": 2.0, "HEARTBEAT": 1.0, "HOME_POSITION": 0.5, "GPS_RAW_INT": 1.0}


# ArduPilot's EKF_STATUS_REPORT (ardupilotmega dialect): its flags say when GUIDED will be
# accepted, which is what a cold ArduCopter is waiting for (session.estimator_ok).
EKF_STATUS_REPORT_ID = 193


# Simulator truth, for scoring SITL flights (dgf_mav.link.truth): PX4 SIH fills
# HIL_STATE_QUATERNION from its ground-truth topics, ArduPilot SITL sends SIM_STATE. Real
# vehicles have nothing to send, so asking costs one acknowledged command.
TRUTH_HZ = 20.0


def px4(position_hz: float = 50.0) -> Px4Dialect:
    streams = _rate_plan({name: 0.0 for name in PX4_OFF if hasattr(mavlink, f"MAVLINK_MSG_ID_{name}")})
    streams.update(_rate_plan(telemetry_plan(position_hz)))
    streams.update(_rate_plan({"HIL_STATE_QUATERNION": TRUTH_HZ}))
    return Px4Dialect(
        modes={
            Mode.OFFBOARD: px4_mode(6),
            Mode.HOLD: px4_mode(4, 3),
            Mode.LAND: px4_mode(4, 6),
            Mode.TAKEOFF: px4_mode(4, 2),
            Mode.RTL: px4_mode(4, 5),
            Mode.POSCTL: px4_mode(3),
        },
        streams=streams,
    )


@dataclass(frozen=True, kw_only=True)
class ArduPilotDialect(Dialect):
    name: str = "ardupilot"
    autopilot: int = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
    needs_takeoff_command: bool = True
    setpoints_before_offboard: bool = False
    retry_offboard: bool = True
    # Velocity only, the acceleration folded in as a lead: see the module docstring for why not
    # velocity + acceleration. ArduCopter's velocity response (63 % of a step at 0.93 s on 4.7
    # SITL, default PSC/WPNAV parameters) alone would want ~0.9 s, but the flight's guidance
    # already asks a slow vehicle for more (the identified-response inverse, bounded), and the
    # two together over-lead: N=8 two_holes on real ArduCopter, 0.9 s: 1 collision (1.68 m),
    # 0.5 s: 0 collisions, minimum pair 2.66 m, top speed 2.97 m/s.
    type_mask: int = TYPE_MASK_VEL
    velocity_lead_s: float = 0.5

    def set_mode_params(self, mode: Mode) -> tuple[float, float, float]:
        return float(MODE_FLAG_CUSTOM), float(self.modes[mode]), 0.0


def ardupilot(position_hz: float = 50.0) -> ArduPilotDialect:
    # ArduPilot sends nothing but HEARTBEAT until asked, so the plan is only what we need.
    # Hold is BRAKE (17): it stops and keeps position with no pilot input, where LOITER would
    # follow RC sticks; a vehicle someone put in LOITER still counts as holding.
    return ArduPilotDialect(
        modes={Mode.OFFBOARD: 4, Mode.HOLD: 17, Mode.LAND: 9, Mode.RTL: 6, Mode.POSCTL: 16},
        aliases={5: Mode.HOLD},
        streams={**_rate_plan({**telemetry_plan(position_hz), "SIM_STATE": TRUTH_HZ}), EKF_STATUS_REPORT_ID: 2.0},
    )


# What we can fly. Anything else (MAV_AUTOPILOT_GENERIC, a companion computer, another GCS's
# vehicle sim) would be sent PX4 mode numbers that mean something else to it: refused.
SUPPORTED_AUTOPILOTS = (mavlink.MAV_AUTOPILOT_PX4, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)


def autopilot_name(autopilot: int) -> str:
    entry = mavlink.enums["MAV_AUTOPILOT"].get(autopilot)
    return entry.name if entry is not None else f"MAV_AUTOPILOT {autopilot}"


def dialect_for(autopilot: int, *, position_hz: float = 50.0) -> Dialect:
    """Pick by HEARTBEAT.autopilot; an autopilot not in :data:`SUPPORTED_AUTOPILOTS` is a ValueError
    (the session never locks onto one, see ``VehicleSession.unsupported``)."""
    if autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
        return ardupilot(position_hz)
    if autopilot == mavlink.MAV_AUTOPILOT_PX4:
        return px4(position_hz)
    raise ValueError(f"{autopilot_name(autopilot)} is not supported (PX4 or ArduPilot only)")
