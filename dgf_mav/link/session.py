"""One vehicle over one link: discovery, telemetry, commands, setpoints.

A session owns a channel and a codec. Incoming datagrams are decoded (only the message ids
the flight uses: the codec skips the rest from the header) and dispatched by id; positions go
straight into the shared :class:`~dgf_mav.link.telemetry.TelemetryTable` row of this vehicle.
The session locks onto the first autopilot HEARTBEAT's sysid/compid and ignores other
senders on the link (a second GCS, a camera component, a second vehicle on the same port),
counting them and reporting each foreign autopilot once. Samples that are absurd (NaN, 100 km
away, 100 m/s) or whose vehicle clock jumps are refused and counted by reason
(:mod:`dgf_mav.link.plausibility`): the controller must not fly the swarm on them. Once the
flight is armed the vehicle's origin is frozen, so a late or forged GPS_GLOBAL_ORIGIN cannot
teleport it in the mission frame.

Readiness is judged from what real autopilots say while they boot: besides heartbeat,
position, origin and the SYS_STATUS pre-arm bit, ArduPilot's EKF_STATUS_REPORT (its
GUIDED mode is refused until the EKF has an absolute horizontal position, 30-45 s after a
cold start, later than the pre-arm bit), the GPS fix, and the last PreArm STATUSTEXT, so
the operator sees *what* a vehicle waits for and the ready wait can tell progress from a
stuck vehicle (:meth:`VehicleSession.progress_key`).
"""
from __future__ import annotations

import math
import time
from collections import Counter, deque
from collections.abc import Callable
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from dgf_mav.errors import NotConnected
from dgf_mav.link.boot import EKF_STATUS_REPORT, BootState
from dgf_mav.link.clock import ScaledClock
from dgf_mav.link.codec import DISABLED, MavCodec, SigningConfig
from dgf_mav.link.commands import CommandSender, RetryPolicy
from dgf_mav.link.dialects import SUPPORTED_AUTOPILOTS, Dialect, Mode, autopilot_name, dialect_for
from dgf_mav.link.plausibility import VehicleClock, kinematics_problem
from dgf_mav.link.origin import OriginTracking
from dgf_mav.link.frames import (
    Geodetic,
    MissionFrame,
)
from dgf_mav.link.telemetry import TelemetryTable
from dgf_mav.link.timing import ClockRate, OffsetEstimator, RttEstimator
from dgf_mav.link.truth import TRUTH_MESSAGES, TruthTable
from dgf_mav.link.tlog import TlogWriter
from dgf_mav.link.transport import Channel, Transport
from dgf_mav.link.urls import Endpoint

M = mavlink
WANTED = frozenset({
    M.MAVLINK_MSG_ID_HEARTBEAT, M.MAVLINK_MSG_ID_SYS_STATUS, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, M.MAVLINK_MSG_ID_COMMAND_ACK,
    M.MAVLINK_MSG_ID_TIMESYNC, M.MAVLINK_MSG_ID_HOME_POSITION, M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
    M.MAVLINK_MSG_ID_STATUSTEXT, M.MAVLINK_MSG_ID_GPS_RAW_INT, EKF_STATUS_REPORT, *TRUTH_MESSAGES,
})
PREARM_BIT = M.MAV_SYS_STATUS_PREARM_CHECK
_NOT_VEHICLES = {M.MAV_TYPE_GCS, M.MAV_TYPE_ONBOARD_CONTROLLER, M.MAV_TYPE_GIMBAL, M.MAV_TYPE_CAMERA, M.MAV_TYPE_ADSB}

EventSink = Callable[[str, dict[str, Any]], None]


class VehicleSession(OriginTracking):
    def __init__(
        self,
        index: int,
        endpoint: Endpoint,
        *,
        transport: Transport,
        table: TelemetryTable,
        clock: ScaledClock,
        frame: MissionFrame,
        signing: SigningConfig = DISABLED,
        sysid: int = 255,
        compid: int = 190,
        tlog: TlogWriter | None = None,
        retry: RetryPolicy = RetryPolicy(),
        position_hz: float = 50.0,
        on_event: EventSink | None = None,
        truth: TruthTable | None = None,
    ) -> None:
        self.index = index
        self.truth = truth  # simulator truth (SITL only), for scoring; never flown on
        self.endpoint = endpoint
        self.transport = transport
        self.table = table
        self.clock = clock
        self.frame = frame
        self.codec = MavCodec(sysid=sysid, compid=compid, signing=signing, wanted=WANTED)
        self.tlog = tlog
        self.rx_taps: list[Callable[[bytes], None]] = []  # see every received datagram (GCS mirror, loss meter)
        self.position_hz = position_hz
        self.max_speed = math.inf  # horizontal m/s no setpoint may exceed (the flight sets the mission's)
        self.on_event = on_event or (lambda kind, data: None)
        self.label = f"vehicle {index} ({endpoint})"
        self.channel: Channel | None = None
        self.commands = CommandSender(self.send, self.codec.mav, own_sysid=sysid, own_compid=compid,
                                      policy=retry, on_rtt=self._on_command_rtt, label=self.label)
        self.offsets = OffsetEstimator()
        self.clock_rate = ClockRate()
        self.rtt = RttEstimator()
        # discovery
        self.target: tuple[int, int] | None = None  # (sysid, compid) of the autopilot
        self.autopilot: int | None = None
        self.vehicle_type: int | None = None
        self.dialect: Dialect | None = None
        self.custom_mode: int | None = None
        self.mode: Mode | None = None
        self.armed = False
        self.prearm_ok: bool | None = None
        self.landed_state = M.MAV_LANDED_STATE_UNDEFINED
        self.battery_pct: int | None = None  # SYS_STATUS battery_remaining, None until reported
        self.heartbeats = 0
        self.origin_source: str | None = None
        self.vclock = VehicleClock()
        self.rejected: Counter[str] = Counter()  # telemetry refused, by reason
        self.foreign_frames = 0  # frames from other systems/components on this link
        self.foreign_autopilots: set[tuple[int, int]] = set()
        self.unsupported: dict[tuple[int, int], tuple[str, int]] = {}  # src -> (autopilot name, heartbeats)
        self.origin_frozen = False
        self._global_refs: deque[tuple[int, Geodetic]] = deque(maxlen=8)
        self._local_refs: deque[tuple[int, np.ndarray]] = deque(maxlen=64)
        self._timesync_sent: deque[int] = deque(maxlen=16)
        self._timesync_answered = False
        self.boot = BootState()
        self.statustext = self.boot.statustext
        self._handlers = {
            M.MAVLINK_MSG_ID_HEARTBEAT: self._on_heartbeat,
            M.MAVLINK_MSG_ID_SYS_STATUS: self._on_sys_status,
            M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self._on_local_position,
            M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self._on_global_position,
            M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: self._on_gps_origin,
            M.MAVLINK_MSG_ID_COMMAND_ACK: lambda msg, now: self.commands.on_ack(msg),
            M.MAVLINK_MSG_ID_TIMESYNC: self._on_timesync,
            M.MAVLINK_MSG_ID_HOME_POSITION: self._on_home,
            M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self._on_ext_state,
            M.MAVLINK_MSG_ID_STATUSTEXT: self._on_statustext,
            M.MAVLINK_MSG_ID_GPS_RAW_INT: lambda msg, now: self.boot.on_gps_raw(msg),
            EKF_STATUS_REPORT: lambda msg, now: self.boot.on_ekf_status(msg),
        }
        if truth is not None:
            for msgid in TRUTH_MESSAGES:
                self._handlers[msgid] = lambda msg, now: truth.on_message(self.index, msg, now)

    def subscribe(self, msgid: int, handler: Callable[[Any, float], None]) -> None:
        """Also decode ``msgid`` and hand each one to ``handler(msg, now)`` (PARAM_VALUE, ...)."""
        self._handlers[msgid] = handler
        if self.codec.wanted is not None:
            self.codec.wanted = self.codec.wanted | {msgid}

    # ---- bytes ------------------------------------------------------------------------------
    async def open(self) -> None:
        self.channel = await self.transport.open(self.endpoint, self._on_datagram)

    def close(self) -> None:
        if self.channel is not None:
            self.channel.close()

    def send(self, msg: mavlink.MAVLink_message) -> None:
        data = self.codec.encode(msg)
        if self.tlog is not None:
            self.tlog.write(data)
        if self.channel is not None:
            self.channel.send(data)

    def _on_datagram(self, data: bytes) -> None:
        if self.tlog is not None:
            self.tlog.write(data)
        for tap in self.rx_taps:
            try:
                tap(data)
            except Exception:  # noqa: BLE001 - a watcher's bug must not cost the link its telemetry
                self._reject("tap_error")
        now = self.clock.now()
        handlers = self._handlers
        for msg in self.codec.decode(data):
            src = (msg.get_srcSystem(), msg.get_srcComponent())
            if self.target is not None and src != self.target:
                self._foreign(msg, src)
                continue
            self.table.heard_t[self.index] = now
            handler = handlers.get(msg.get_msgId())
            if handler is not None:
                try:
                    handler(msg, now)
                except (ValueError, TypeError, ArithmeticError, OverflowError):
                    self._reject("handler_error")  # a hostile payload must not break the link

    def _foreign(self, msg, src: tuple[int, int]) -> None:
        """Another system on our link: never mixed in; each foreign autopilot reported once."""
        self.foreign_frames += 1
        if msg.get_msgId() != M.MAVLINK_MSG_ID_HEARTBEAT or src in self.foreign_autopilots:
            return
        if msg.type in _NOT_VEHICLES or msg.autopilot == M.MAV_AUTOPILOT_INVALID:
            return
        if len(self.foreign_autopilots) < 16:  # a fuzzer cycling sysids must not flood the record
            self.foreign_autopilots.add(src)
            self.on_event("foreign_vehicle", {"uav": self.index, "url": str(self.endpoint), "sysid": src[0],
                                              "compid": src[1], "locked_sysid": self.target[0] if self.target else None})

    def _reject(self, reason: str) -> None:
        first = reason not in self.rejected
        self.rejected[reason] += 1
        if first:
            self.on_event("telemetry_rejected", {"uav": self.index, "reason": reason})

    def freeze_origin(self) -> None:
        """From arming on, the vehicle's place in the mission frame may no longer move."""
        self.origin_frozen = True

    # ---- telemetry --------------------------------------------------------------------------
    def _on_heartbeat(self, msg, now: float) -> None:
        if msg.type in _NOT_VEHICLES or msg.autopilot == M.MAV_AUTOPILOT_INVALID:
            return
        if self.channel is not None:
            # Only the vehicle's HEARTBEAT may fix where we send: a forged ack or absurd
            # sample from another address must not redirect our setpoints (with signing on,
            # nobody without the key can forge the heartbeat either).
            self.channel.confirm_sender()
        if self.target is None and msg.autopilot not in SUPPORTED_AUTOPILOTS:
            src = (msg.get_srcSystem(), msg.get_srcComponent())  # never locked onto: see dialects
            name, count = self.unsupported.get(src, (autopilot_name(msg.autopilot), 0))
            if count == 0 and len(self.unsupported) < 16:
                self.on_event("autopilot_refused", {"uav": self.index, "sysid": src[0], "autopilot": name})
            if count or len(self.unsupported) < 16:
                self.unsupported[src] = (name, count + 1)
            return
        if self.target is None:
            self.target = (msg.get_srcSystem(), msg.get_srcComponent())
            self.autopilot = msg.autopilot
            self.vehicle_type = msg.type
            self.dialect = dialect_for(msg.autopilot, position_hz=self.position_hz)
            self.on_event("discovered", {"uav": self.index, "sysid": self.target[0], "compid": self.target[1],
                                         "autopilot": self.dialect.name})
        self.heartbeats += 1
        armed = bool(msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
        mode = self.dialect.mode_of(msg.custom_mode) if self.dialect else Mode.OTHER
        if self.heartbeats > 1 and (mode != self.mode or armed != self.armed):
            self.on_event("vehicle_mode", {"uav": self.index, "mode": mode.value, "armed": armed})
        self.custom_mode, self.mode, self.armed = msg.custom_mode, mode, armed

    def _on_sys_status(self, msg, now: float) -> None:
        if 0 <= msg.battery_remaining <= 100:  # -1: the autopilot does not estimate it
            self.battery_pct = int(msg.battery_remaining)
        present = msg.onboard_control_sensors_present & PREARM_BIT
        self.prearm_ok = bool(msg.onboard_control_sensors_health & PREARM_BIT) if present else True

    def _on_ext_state(self, msg, now: float) -> None:
        self.landed_state = msg.landed_state

    def _on_local_position(self, msg, now: float) -> None:
        pos, vel = (msg.x, msg.y, msg.z), (msg.vx, msg.vy, msg.vz)
        problem = kinematics_problem(pos, vel)
        if problem is not None:
            self._reject(problem)
            return
        vt = msg.time_boot_ms * 1e-3
        verdict = self.vclock.check(vt, now)
        if verdict == "old":
            return  # reordered or duplicated datagram: keep the newer sample
        if verdict == "jump":
            self._reject("time_jump")
            return
        if verdict in ("reboot", "resync"):
            self.on_event("vehicle_reboot" if verdict == "reboot" else "vehicle_clock_resync", {"uav": self.index})
            self.clock_rate.reset()
        self.offsets.add(vt, now)
        if (change := self.clock_rate.add(vt, now)) is not None:  # "slow" or "ok"
            self.on_event(f"vehicle_clock_{change}", {"uav": self.index, "rate": round(self.clock_rate.rate, 3)})
        i = self.index
        t = self.table
        t.local[i] = pos
        t.vel[i] = vel
        t.sample_t[i] = vt + self.offsets.offset - self.rtt.one_way
        t.arrival_t[i] = now
        t.samples[i] += 1
        if self.origin_source is None:
            self._local_refs.append((msg.time_boot_ms, t.local[i].copy()))
            self._try_global_pairing()

    def _on_timesync(self, msg, now: float) -> None:
        if msg.tc1 == 0 or msg.ts1 not in self._timesync_sent:
            return  # the vehicle's own request, or an answer to someone else
        self._timesync_sent.remove(msg.ts1)
        if not self._timesync_answered:
            # From now on only TIMESYNC measures the link: its answers are matched by a unique
            # stamp, whereas an ack names only the command id, so a duplicated or late ack of
            # the previous command of that id reads as a near-zero round trip and would pull
            # the (minimum-based) delay estimate, and with it the prediction, to zero.
            self._timesync_answered = True
            self.rtt = RttEstimator()
        self.rtt.add((time.monotonic_ns() - msg.ts1) * 1e-9 * self.clock.scale)

    def _on_command_rtt(self, rtt_wall: float) -> None:
        if not self._timesync_answered:
            self.rtt.add(rtt_wall * self.clock.scale)

    def _on_statustext(self, msg, now: float) -> None:
        text = msg.text if isinstance(msg.text, str) else bytes(msg.text).decode(errors="replace")
        text = text.rstrip("\x00")
        self.boot.on_text(text)
        if msg.severity <= M.MAV_SEVERITY_WARNING:
            self.on_event("statustext", {"uav": self.index, "severity": int(msg.severity), "text": text.rstrip("\x00")})

    # ---- readiness --------------------------------------------------------------------------
    @property
    def has_position(self) -> bool:
        return bool(self.table.samples[self.index] > 0)

    @property
    def has_origin(self) -> bool:
        return bool(self.table.offset_known[self.index])

    @property
    def estimator_ok(self) -> bool | None:
        """ArduPilot: the EKF can fly GUIDED; ``None`` without EKF_STATUS_REPORT (PX4, the mock)."""
        return self.boot.estimator_ok

    def missing(self) -> list[str]:
        """What this vehicle still lacks before the flight can start ([] = ready)."""
        out = []
        if self.target is None:
            out.append("heartbeat")
        if not self.has_position:
            out.append("position")
        if not self.has_origin:
            out.append("origin")
        if self.prearm_ok is not True:
            out.append("pre-arm checks" if self.prearm_ok is False else "SYS_STATUS")
        if self.estimator_ok is False:
            out.append("estimator")
        return out

    def waiting_for(self) -> list[str]:
        """:meth:`missing` with what the vehicle itself says about it, for the operator."""
        items = self.missing()
        details = [self.boot.detail(item) if self.target is not None else "" for item in items]
        out = []
        for k, (item, detail) in enumerate(zip(items, details)):
            said_later = detail in details[k + 1:]  # "position, origin, estimator (GPS ...)": said once, last
            out.append(f"{item} ({detail})" if detail and not said_later else item)
        return out

    def progress_key(self) -> tuple:
        """Changes whenever the vehicle visibly gets nearer to ready: what is missing, the EKF
        flags, the GPS fix, a STATUSTEXT not seen before. Heartbeats alone are not progress: a
        vehicle stuck on a failed pre-arm check heartbeats for ever."""
        return (tuple(self.missing()), *self.boot.key())

    # ---- sending ----------------------------------------------------------------------------
    def _time_boot_ms(self) -> int:
        return int(self.clock.now() * 1000) & 0xFFFFFFFF

    def send_gcs_heartbeat(self) -> None:
        self.send(self.codec.mav.heartbeat_encode(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE))

    def send_timesync(self) -> None:
        ts1 = time.monotonic_ns()
        self._timesync_sent.append(ts1)
        # This pymavlink's TIMESYNC has no target fields (passing them raised TypeError and
        # silently ended the timesync task): the unique ts1 is what matches the answer.
        self.send(self.codec.mav.timesync_encode(0, ts1))

    def send_setpoint(self, vel: tuple[float, float, float], acc: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        """Velocity with acceleration in LOCAL_NED (frame-independent for NED frames), in the
        form this vehicle's autopilot reads as meant (:meth:`Dialect.wire_setpoint`)."""
        if self.target is None:
            return
        if self.dialect is not None:
            mask, vel, acc = self.dialect.wire_setpoint(vel, acc, self.max_speed)
        else:
            mask = 0x0C07
        self.send(self.codec.mav.set_position_target_local_ned_encode(
            self._time_boot_ms(), self.target[0], self.target[1], M.MAV_FRAME_LOCAL_NED, mask,
            0.0, 0.0, 0.0, vel[0], vel[1], vel[2], acc[0], acc[1], acc[2], 0.0, 0.0))

    async def command(self, command: int, *params: float, policy: RetryPolicy | None = None) -> int:
        if self.target is None:
            raise NotConnected("no heartbeat yet")
        return await self.commands.command(command, params, target_system=self.target[0],
                                           target_component=self.target[1], policy=policy)

    async def set_mode(self, mode: Mode) -> int:
        return await self.command(M.MAV_CMD_DO_SET_MODE, *self.dialect.set_mode_params(mode))

    async def arm(self, arm: bool = True) -> int:
        return await self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0 if arm else 0.0)

    async def takeoff(self, altitude: float) -> int:
        return await self.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, altitude)

    async def request_message(self, msgid: int) -> int:
        return await self.command(M.MAV_CMD_REQUEST_MESSAGE, float(msgid))

    async def set_message_interval(self, msgid: int, hz: float) -> int:
        interval = -1.0 if hz <= 0 else 1e6 / hz
        return await self.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, float(msgid), interval)
