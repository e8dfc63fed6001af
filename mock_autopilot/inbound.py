"""How a mock PX4 vehicle answers what arrives: commands, setpoints, parameters, time sync.

Why a mixin of its own: :class:`~mock_autopilot.autopilot.Vehicle` owns state, modes and
failsafes; this is the message-by-message protocol on top, looked up by name through
``HANDLERS``/``COMMANDS`` so that a firmware subclass (ArduCopter) overrides one rule by
defining one method.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import common as mavlink

from mock_autopilot import modes, setpoints, streams
from mock_autopilot.modes import AutoSub, Main

__all__ = ["ACCEPTED", "COMMANDS", "DENIED", "FORCE_MAGIC", "HANDLERS", "Inbound", "TEMP_REJECTED", "UNSUPPORTED"]

M = mavlink
ACCEPTED = M.MAV_RESULT_ACCEPTED
DENIED = M.MAV_RESULT_DENIED
UNSUPPORTED = M.MAV_RESULT_UNSUPPORTED
TEMP_REJECTED = M.MAV_RESULT_TEMPORARILY_REJECTED
FORCE_MAGIC = 21196  # ARM_DISARM param2 that skips checks


class Inbound:
    """Message and command handlers of :class:`~mock_autopilot.autopilot.Vehicle` (PX4 rules)."""

    if TYPE_CHECKING:  # provided by Vehicle
        def __getattr__(self, name: str) -> Any: ...

    # ---------------------------------------------------------------- inbound

    def handle(self, msg: mavlink.MAVLink_message, now: float, link: int = 0) -> list[mavlink.MAVLink_message]:
        """React to one decoded message from ``link``; returns the replies (sent back on it)."""
        if link >= len(self.schedules):
            link = 0
        self.link = link
        try:
            return self._handle(msg, now)
        finally:
            self.link = 0

    def _handle(self, msg: mavlink.MAVLink_message, now: float) -> list[mavlink.MAVLink_message]:
        if not self.listening(now):
            self.counters["ignored_booting"] += 1
            return []
        target = getattr(msg, "target_system", 0)
        if target not in (0, self.sysid):
            self.counters["foreign_target"] += 1
            return []
        handler = self.HANDLERS.get(msg.get_msgId())
        if handler is None:
            self.counters["ignored_msg"] += 1
            return []
        self.counters["handled"] += 1
        try:
            return getattr(self, handler)(msg, now)
        except (ValueError, TypeError, OverflowError):
            # Hostile but well-formed payloads (NaN where an integer belongs, ...) must not
            # take the vehicle down; PX4 would reject them too.
            self.counters["bad_payload"] += 1
            if hasattr(msg, "command"):
                return [self._ack(msg, msg.command, M.MAV_RESULT_FAILED)]
            return []

    def _ack(self, msg: mavlink.MAVLink_message, command: int, result: int) -> mavlink.MAVLink_message:
        self.counters[f"ack_{result}"] += 1
        return M.MAVLink_command_ack_message(
            command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
        )

    def _on_command(self, msg: mavlink.MAVLink_message, now: float) -> list[mavlink.MAVLink_message]:
        if msg.target_component not in (0, self.compid):
            self.counters["foreign_target"] += 1
            return []
        if msg.get_msgId() == M.MAVLINK_MSG_ID_COMMAND_INT:
            params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.x, msg.y, msg.z)
        else:
            params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        command = msg.command
        handler = self.COMMANDS.get(command)
        if handler is None:
            self.counters["unsupported_command"] += 1
            return [self._ack(msg, command, UNSUPPORTED)]
        result, extra = getattr(self, handler)(params, now)
        return [self._ack(msg, command, result), *extra]

    def _cmd_arm(self, p: tuple, now: float) -> tuple[int, list]:
        force = _int(p[1]) == FORCE_MAGIC
        if p[0] >= 0.5:
            if self.armed:
                return ACCEPTED, []
            if not force:
                if not self.ready(now):
                    self._statustext(M.MAV_SEVERITY_CRITICAL, "Arming denied: preflight checks")
                    return DENIED, []
                if self.mode == modes.LAND and self.landed:
                    self._statustext(M.MAV_SEVERITY_CRITICAL, "Arming denied: land mode")
                    return DENIED, []
                if self.mode == modes.OFFBOARD and not self.offboard_signal(now):
                    return DENIED, []
            self._arm(now)
            return ACCEPTED, []
        if not self.armed:
            return ACCEPTED, []
        if not self.landed and not force:
            self._statustext(M.MAV_SEVERITY_CRITICAL, "Disarming denied: not landed")
            return DENIED, []
        self._disarm(now, reason="external command", force=force)
        return ACCEPTED, []

    def _cmd_set_mode(self, p: tuple, now: float) -> tuple[int, list]:
        base = _int(p[0])
        if not base & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return UNSUPPORTED, []
        main, sub = _int(p[1]), _int(p[2])
        if main == Main.OFFBOARD:
            if not self.offboard_signal(now):
                self._statustext(M.MAV_SEVERITY_CRITICAL, "Switching to Offboard is currently not possible")
                return DENIED, []
            self.failsafe = None
            self._enter(modes.OFFBOARD, now)
            return ACCEPTED, []
        if main == Main.AUTO:
            mode = {
                AutoSub.LOITER: modes.LOITER,
                AutoSub.LAND: modes.LAND,
                AutoSub.TAKEOFF: modes.TAKEOFF,
                AutoSub.RTL: modes.RTL,
            }.get(sub)
            if mode is None:
                return DENIED, []  # MISSION without a mission, FOLLOW_TARGET, ...
            self._enter(mode, now)
            return ACCEPTED, []
        # Manual modes need RC, which a SITL/offboard set-up does not have.
        return DENIED, []

    def _cmd_takeoff(self, p: tuple, now: float) -> tuple[int, list]:
        if not self.landed and self.mode != modes.TAKEOFF:
            return ACCEPTED, []  # already flying: PX4 acks and keeps going
        alt_amsl = p[6]
        if math.isfinite(alt_amsl):
            rel = alt_amsl - self.home_lla[2]
            if rel > 0.5:
                self.params.values["MIS_TAKEOFF_ALT"] = float(rel)
        self._enter(modes.TAKEOFF, now)
        return ACCEPTED, []

    def _cmd_land(self, p: tuple, now: float) -> tuple[int, list]:
        self._enter(modes.LAND, now)
        return ACCEPTED, []

    def _cmd_rtl(self, p: tuple, now: float) -> tuple[int, list]:
        if self.landed:
            return DENIED, []
        self._enter(modes.RTL, now)
        return ACCEPTED, []

    def _cmd_set_interval(self, p: tuple, now: float) -> tuple[int, list]:
        msgid = _int(p[0])
        if msgid not in self.BUILDERS:
            return DENIED, []
        if not math.isfinite(p[1]):
            return DENIED, []
        self.schedule.set_interval(msgid, p[1], now)
        return ACCEPTED, []

    def _cmd_get_interval(self, p: tuple, now: float) -> tuple[int, list]:
        msgid = _int(p[0])
        interval = self.schedule.interval_us(msgid) if msgid in self.BUILDERS else 0
        return ACCEPTED, [M.MAVLink_message_interval_message(msgid, interval)]

    def _cmd_request_message(self, p: tuple, now: float) -> tuple[int, list]:
        builder = self.BUILDERS.get(_int(p[0]))
        if builder is None:
            return DENIED, []
        msg = builder(self, now)
        return ACCEPTED, [] if msg is None else [msg]

    def _cmd_request_version(self, p: tuple, now: float) -> tuple[int, list]:
        return ACCEPTED, [streams.autopilot_version(self, now)]

    def _cmd_reboot(self, p: tuple, now: float) -> tuple[int, list]:
        if _int(p[0]) != 1 or self.armed:
            return DENIED, []
        self.reboot_requested = True  # the swarm reboots us after the ACK has gone out
        return ACCEPTED, []

    def _on_setpoint(self, msg: mavlink.MAVLink_message, now: float) -> list[mavlink.MAVLink_message]:
        sp = setpoints.parse(msg, self.physics, self.i)
        if sp is None:
            self.counters["invalid_setpoint"] += 1
            return []
        self.counters["setpoints"] += 1
        self.setpoint = sp
        self.sp_times = (self.sp_times[1], now)
        if self.mode == modes.OFFBOARD and self.failsafe is None:
            setpoints.apply(sp, self.physics, self.i)
        return []

    def _on_param_list(self, msg: mavlink.MAVLink_message, now: float) -> list[mavlink.MAVLink_message]:
        return [self.params.message(name) for name in self.params.names()]

    def _on_param_read(self, msg: mavlink.MAVLink_message, now: float) -> list[mavlink.MAVLink_message]:
        names = self.params.names()
        name = _param_name(msg.param_id)
        if msg.param_index >= 0:
            if msg.param_index >= len(names):
                return []
            name = names[msg.param_index]
        if name not in self.params.values:
            self.counters["unknown_param"] += 1
            return []
        return [self.params.message(name)]

    def _on_param_set(self, msg: mavlink.MAVLink_message, now: float) -> list[mavlink.MAVLink_message]:
        name = _param_name(msg.param_id)
        if not self.params.set_from_wire(name, msg.param_value, msg.param_type):
            self.counters["unknown_param"] += 1
            self._statustext(M.MAV_SEVERITY_ERROR, f"unknown param: {name}")
            return []
        self.apply_params()
        return [self.params.message(name)]

    def _on_timesync(self, msg: mavlink.MAVLink_message, now: float) -> list[mavlink.MAVLink_message]:
        if msg.tc1 != 0:
            return []  # a reply to our own request
        return [M.MAVLink_timesync_message(self.ns(now), msg.ts1)]

    def _on_ping(self, msg: mavlink.MAVLink_message, now: float) -> list[mavlink.MAVLink_message]:
        if msg.target_system != 0:
            return []  # a response to a ping of ours
        return [M.MAVLink_ping_message(msg.time_usec, msg.seq, msg.get_srcSystem(), msg.get_srcComponent())]

    def _on_heartbeat(self, msg: mavlink.MAVLink_message, now: float) -> list[mavlink.MAVLink_message]:
        return []

    def _on_mission_count(self, msg: mavlink.MAVLink_message, now: float) -> list[mavlink.MAVLink_message]:
        return self.fence.on_count(msg, self.sysid, 1)

    def _on_mission_item_int(self, msg: mavlink.MAVLink_message, now: float) -> list[mavlink.MAVLink_message]:
        return self.fence.on_item(msg)


def _int(value: float, default: int = 0) -> int:
    """Command parameters arrive as floats and clients send NaN for "unused"."""
    return int(round(value)) if math.isfinite(value) else default


def _param_name(raw: bytes | str) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return raw.split("\x00", 1)[0]


# Handlers by method name, so firmware subclasses override them by defining the method.
_HANDLERS = {
    M.MAVLINK_MSG_ID_COMMAND_LONG: "_on_command",
    M.MAVLINK_MSG_ID_COMMAND_INT: "_on_command",
    M.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED: "_on_setpoint",
    M.MAVLINK_MSG_ID_PARAM_REQUEST_LIST: "_on_param_list",
    M.MAVLINK_MSG_ID_PARAM_REQUEST_READ: "_on_param_read",
    M.MAVLINK_MSG_ID_PARAM_SET: "_on_param_set",
    M.MAVLINK_MSG_ID_TIMESYNC: "_on_timesync",
    M.MAVLINK_MSG_ID_PING: "_on_ping",
    M.MAVLINK_MSG_ID_HEARTBEAT: "_on_heartbeat",
    M.MAVLINK_MSG_ID_MISSION_COUNT: "_on_mission_count",
    M.MAVLINK_MSG_ID_MISSION_ITEM_INT: "_on_mission_item_int",
}

_COMMANDS = {
    M.MAV_CMD_COMPONENT_ARM_DISARM: "_cmd_arm",
    M.MAV_CMD_DO_SET_MODE: "_cmd_set_mode",
    M.MAV_CMD_NAV_TAKEOFF: "_cmd_takeoff",
    M.MAV_CMD_NAV_LAND: "_cmd_land",
    M.MAV_CMD_NAV_RETURN_TO_LAUNCH: "_cmd_rtl",
    M.MAV_CMD_SET_MESSAGE_INTERVAL: "_cmd_set_interval",
    M.MAV_CMD_GET_MESSAGE_INTERVAL: "_cmd_get_interval",
    M.MAV_CMD_REQUEST_MESSAGE: "_cmd_request_message",
    M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: "_cmd_request_version",
    M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: "_cmd_reboot",
}

HANDLERS = _HANDLERS
COMMANDS = _COMMANDS
