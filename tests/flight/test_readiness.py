"""The ready wait on real UDP sockets: it waits while a vehicle makes progress, however long,
and fails, naming the vehicle and what it waits for, once nothing changes for the timeout.

The vehicles are small scripted MAVLink peers (sockets + our codec) that boot the way a cold
ArduCopter does: heartbeat first, then EKF_STATUS_REPORT flags converging, STATUSTEXTs, the
GPS fix, the pre-arm bit last. The fleet, sessions and wait are the flight's own.
"""
from __future__ import annotations

import asyncio
import socket
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as apm
from pymavlink.dialects.v20 import common as M

from dgf_mav.errors import LinkError
from dgf_mav.flight.fleet import Fleet
from dgf_mav.flight.readiness import wait_ready
from dgf_mav.link.clock import ScaledClock
from dgf_mav.link.frames import Geodetic, MissionFrame
from dgf_mav.link.session import VehicleSession
from dgf_mav.link.telemetry import TelemetryTable
from dgf_mav.link.transport import NetworkTransport
from dgf_mav.link.urls import Endpoint

ORIGIN = Geodetic(47.397742, 8.545594, 488.0)
PREARM = M.MAV_SYS_STATUS_PREARM_CHECK
EKF_GOOD = (apm.EKF_ATTITUDE | apm.EKF_VELOCITY_HORIZ | apm.EKF_VELOCITY_VERT | apm.EKF_POS_HORIZ_REL
            | apm.EKF_POS_HORIZ_ABS | apm.EKF_POS_VERT_ABS | apm.EKF_PRED_POS_HORIZ_REL | apm.EKF_PRED_POS_HORIZ_ABS)


class BootingCopter:
    """ArduCopter-like boot on a UDP client socket: ``stages`` is a list of (delay s, state)."""

    def __init__(self, sysid: int, port: int, stages: list[tuple[float, dict]]) -> None:
        self.mav = apm.MAVLink(None, srcSystem=sysid, srcComponent=1)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.dest = ("127.0.0.1", port)
        self.stages = stages
        self.state: dict = {"ekf": 0, "fix": 0, "prearm": False, "position": False, "texts": []}

    def send(self, msg) -> None:
        self.sock.sendto(msg.pack(self.mav), self.dest)

    def _answer_commands(self) -> None:
        while True:
            try:
                data = self.sock.recv(65536)
            except BlockingIOError:
                return
            for msg in self.mav.parse_buffer(data) or []:
                if msg.get_type() == "COMMAND_LONG":
                    self.send(self.mav.command_ack_encode(msg.command, M.MAV_RESULT_ACCEPTED, 0, 0,
                                                          msg.get_srcSystem(), msg.get_srcComponent()))

    async def run(self) -> None:
        start = time.monotonic()
        stages = list(self.stages)
        t_ms = 0
        while True:
            now = time.monotonic() - start
            while stages and now >= stages[0][0]:
                _, change = stages.pop(0)
                texts = change.pop("texts", [])
                self.state.update(change)
                for text in texts:
                    self.send(self.mav.statustext_encode(M.MAV_SEVERITY_INFO, text.encode()))
            s = self.state
            t_ms += 100
            self.send(self.mav.heartbeat_encode(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0, M.MAV_STATE_STANDBY))
            self.send(self.mav.ekf_status_report_encode(s["ekf"], 0.1, 0.1, 0.1, 0.1, 0.0))
            self.send(self.mav.gps_raw_int_encode(t_ms * 1000, s["fix"], 0, 0, 0, 0, 0, 0, 0, 10 if s["fix"] else 0))
            health = PREARM if s["prearm"] else 0
            self.send(self.mav.sys_status_encode(PREARM, PREARM, health, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0))
            if s["position"]:
                self.send(self.mav.local_position_ned_encode(t_ms, 0, 0, 0, 0, 0, 0))
                self.send(self.mav.global_position_int_encode(t_ms, int(ORIGIN.lat * 1e7), int(ORIGIN.lon * 1e7),
                                                              int(ORIGIN.alt * 1000), 0, 0, 0, 0, 0))
            self._answer_commands()
            await asyncio.sleep(0.1)


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


async def _wait(stages_per_vehicle: list[list[tuple[float, dict]]], timeout_s: float):
    ports = [_free_port() for _ in stages_per_vehicle]
    table = TelemetryTable(len(ports))
    transport = NetworkTransport()
    events: list[tuple[str, dict]] = []
    sessions = [VehicleSession(i, Endpoint("udpin", "127.0.0.1", p), transport=transport, table=table,
                               clock=ScaledClock(), frame=MissionFrame(ORIGIN)) for i, p in enumerate(ports)]
    fleet = Fleet(sessions, ScaledClock())
    await fleet.open()
    vehicles = [BootingCopter(i + 1, p, st) for i, (p, st) in enumerate(zip(ports, stages_per_vehicle))]
    tasks = [asyncio.create_task(v.run()) for v in vehicles]
    lines: list[str] = []
    spawned: list[asyncio.Task] = []

    def spawn(coro, name):
        task = asyncio.ensure_future(coro)
        spawned.append(task)
        return task

    started = time.monotonic()
    try:
        await wait_ready(fleet, timeout_s=timeout_s, spawn=spawn, emit=lambda kind, **d: events.append((kind, d)),
                         progress=lambda ready, n: None, waiting_line=lines.append)
        return time.monotonic() - started, events, lines, sessions
    finally:
        for task in tasks + spawned:
            task.cancel()
        await asyncio.gather(*tasks, *spawned, return_exceptions=True)
        fleet.close()
        for v in vehicles:
            v.sock.close()


# A cold ArduCopter, compressed: every stage comes later than the timeout after the start,
# but never more than 0.6 s after the previous one.
COLD = [(0.5, {"ekf": apm.EKF_ATTITUDE | apm.EKF_CONST_POS_MODE, "texts": ["EKF3 IMU0 initialised"]}),
        (1.1, {"fix": 3, "texts": ["EKF3 IMU0 tilt alignment complete"]}),
        (1.7, {"ekf": apm.EKF_ATTITUDE | apm.EKF_VELOCITY_HORIZ | apm.EKF_CONST_POS_MODE,
               "texts": ["PreArm: Need Position Estimate"]}),
        (2.3, {"position": True, "texts": ["EKF3 IMU0 origin set"]}),
        (2.9, {"ekf": EKF_GOOD, "texts": ["EKF3 IMU0 is using GPS"]}),
        (3.4, {"prearm": True})]


async def test_a_slow_boot_that_keeps_progressing_outlasts_the_timeout() -> None:
    took, events, lines, sessions = await _wait([COLD], timeout_s=1.5)
    assert took > 3.0, "ready before the last stage: the wait did not wait for the EKF and the pre-arm bit"
    waited = [d["missing"] for kind, d in events if kind == "vehicle_waiting"]
    assert any(any(m.startswith("estimator") for m in w) for w in waited), waited
    assert any("pre-arm checks (PreArm: Need Position Estimate)" in m for w in waited for m in w), waited
    assert any(line.startswith("0: ") for line in lines)
    assert sessions[0].estimator_ok is True
    assert [kind for kind, _ in events][-2:] == ["vehicle_ready", "ready"]


async def test_a_stuck_vehicle_fails_after_the_timeout_without_progress_naming_what_it_lacks() -> None:
    # Its estimate is good, but a pre-arm check fails for ever: an operator problem, no waiting helps.
    stuck = [(0.3, {"ekf": EKF_GOOD, "fix": 3, "position": True, "texts": ["PreArm: Compass not calibrated"]})]
    with pytest.raises(LinkError) as err:
        await _wait([COLD, stuck], timeout_s=1.5)
    text = str(err.value)
    assert "1 of 2 vehicles not ready (no progress for 1.5 s)" in text, text
    assert "pre-arm checks (PreArm: Compass not calibrated)" in text, text
    assert "\n" not in text


async def test_an_estimator_still_converging_is_waited_for_through_a_long_silence() -> None:
    # Like a cold ArduCopter between "origin set" and "is using GPS": nothing changes for
    # longer than the timeout, but the vehicle heartbeats and lacks only its EKF.
    quiet = [(0.2, {"ekf": apm.EKF_ATTITUDE | apm.EKF_VELOCITY_HORIZ | apm.EKF_CONST_POS_MODE, "fix": 3,
                    "position": True, "texts": ["EKF3 IMU0 origin set"]}),
             (3.5, {"ekf": EKF_GOOD, "prearm": True, "texts": ["EKF3 IMU0 is using GPS"]})]
    took, events, lines, _ = await _wait([quiet], timeout_s=1.0)
    assert took > 3.4
    assert any(line.startswith("0: ") and "estimator (GPS fix 3, 10 sats, EKF not using GPS yet)" in line
               for line in lines), lines[-3:]


async def test_a_gps_that_never_gets_a_fix_ends_at_the_hard_cap(monkeypatch) -> None:
    from dgf_mav.flight import readiness

    monkeypatch.setattr(readiness, "HARD_CAP_FACTOR", 3.0)
    never = [(0.2, {"ekf": apm.EKF_ATTITUDE | apm.EKF_CONST_POS_MODE, "position": True})]
    with pytest.raises(LinkError, match=r"not ready \(still waiting after 1.5 s\).*estimator \(GPS no fix"):
        await _wait([never], timeout_s=0.5)


async def test_silence_is_reported_as_no_mavlink() -> None:
    port = _free_port()
    table = TelemetryTable(1)
    sessions = [VehicleSession(0, Endpoint("udpin", "127.0.0.1", port), transport=NetworkTransport(), table=table,
                               clock=ScaledClock(), frame=MissionFrame(ORIGIN))]
    fleet = Fleet(sessions, ScaledClock())
    await fleet.open()
    try:
        with pytest.raises(LinkError, match=rf"no MAVLink from 1 of 1 vehicles within 0.5 s: udpin://127.0.0.1:{port}"):
            await wait_ready(fleet, timeout_s=0.5, spawn=lambda c, n: asyncio.ensure_future(c),
                             emit=lambda kind, **d: None, progress=lambda r, n: None)
    finally:
        fleet.close()
