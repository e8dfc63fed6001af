"""Several vehicles on one link: real UDP sockets and a real pty, real MAVLink bytes.

Vehicles here are plain sockets speaking MAVLink through our codec; the sessions under test
are the flight's own, opened through the default NetworkTransport.
"""
from __future__ import annotations

import asyncio
import os
import socket
import tty

import pytest
from pymavlink.dialects.v20 import common as mavlink

from dgf_mav.errors import UrlError
from dgf_mav.link.clock import ScaledClock
from dgf_mav.link.codec import MavCodec
from dgf_mav.link.frames import Geodetic, MissionFrame
from dgf_mav.link.session import VehicleSession
from dgf_mav.link.telemetry import TelemetryTable
from dgf_mav.link.transport import NetworkTransport
from dgf_mav.link.urls import Endpoint, parse_url, parse_urls

M = mavlink


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class UdpVehicle:
    """A vehicle on its own UDP source port, sending to the ground's one port."""

    def __init__(self, sysid: int, ground_port: int, *, mav_type: int = M.MAV_TYPE_QUADROTOR,
                 autopilot: int = M.MAV_AUTOPILOT_ARDUPILOTMEGA) -> None:
        self.sysid = sysid
        self.codec = MavCodec(sysid=sysid, compid=1)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.ground = ("127.0.0.1", ground_port)
        self.mav_type, self.autopilot = mav_type, autopilot

    def heartbeat(self) -> None:
        self.sock.sendto(self.codec.encode(self.codec.mav.heartbeat_encode(
            self.mav_type, self.autopilot, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0, M.MAV_STATE_STANDBY)), self.ground)

    def position(self, t_ms: int, x: float) -> None:
        self.sock.sendto(self.codec.encode(self.codec.mav.local_position_ned_encode(t_ms, x, 0, -10, 0, 0, 0)),
                         self.ground)

    def received(self) -> list:
        out = []
        while True:
            try:
                data = self.sock.recv(65536)
            except BlockingIOError:
                return out
            out += MavCodec(sysid=0, compid=0).decode(data)

    def close(self) -> None:
        self.sock.close()


def _sessions(endpoints: list[Endpoint], transport: NetworkTransport) -> tuple[list[VehicleSession], list]:
    table = TelemetryTable(len(endpoints))
    events: list = []
    sessions = [VehicleSession(i, ep, transport=transport, table=table, clock=ScaledClock(),
                               frame=MissionFrame(Geodetic(47.0, 8.0, 400.0)),
                               on_event=lambda kind, data: events.append((kind, data)))
                for i, ep in enumerate(endpoints)]
    return sessions, events


async def _until(cond, seconds: float = 5.0) -> None:
    for _ in range(int(seconds / 0.01)):
        if cond():
            return
        await asyncio.sleep(0.01)
    raise AssertionError("condition not met in time")


def test_shared_url_forms() -> None:
    eps = parse_url("udpin://0.0.0.0:14550?count=3")
    assert [e.slot for e in eps] == [0, 1, 2] and {e.link for e in eps} == {Endpoint("udpin", "0.0.0.0", 14550)}
    assert [e.sysid for e in parse_url("udp://:14550?sysid=1-2,7")] == [1, 2, 7]
    assert str(parse_url("udp://:14550?sysid=7")[0]) == "udpin://0.0.0.0:14550#sysid=7"
    assert parse_url("serial:///dev/ttyUSB0:57600") == [Endpoint("serial", "/dev/ttyUSB0", 57600)]
    assert len(parse_url("serial:///dev/ttyUSB0:57600?count=4")) == 4
    for bad, fragment in [("udpin://0.0.0.0:14540-14541?count=2", "one shared port"),
                          ("udp://:14550?count=0", "count must be 1-255"),
                          ("udp://:14550?sysid=3-1", "ascending"), ("udp://:14550?sysid=1,1", "twice"),
                          ("udp://:14550?count=2&sysid=1", "count=2 but 1"), ("udp://:14550?n=2", "unknown"),
                          ("serial:///dev/ttyUSB0", "serial://DEVICE:BAUD"), ("serial:///dev/x:0", "baud")]:
        with pytest.raises(UrlError, match=fragment):
            parse_url(bad)
    with pytest.raises(UrlError, match="given twice"):
        parse_urls(["udp://:14550?count=2", "udp://:14550"])


async def test_one_udp_port_many_vehicles_each_gets_its_own_frames_and_answers() -> None:
    port = _free_udp_port()
    endpoints = parse_url(f"udpin://127.0.0.1:{port}?count=2")
    transport = NetworkTransport()
    sessions, events = _sessions(endpoints, transport)
    for s in sessions:
        await s.open()
    v7, v3 = UdpVehicle(7, port), UdpVehicle(3, port)
    gcs = UdpVehicle(200, port, mav_type=M.MAV_TYPE_GCS, autopilot=M.MAV_AUTOPILOT_INVALID)
    generic = UdpVehicle(201, port, autopilot=M.MAV_AUTOPILOT_GENERIC)  # not flyable: takes no slot
    stranger = UdpVehicle(9, port)
    try:
        gcs.heartbeat()  # a second ground station on the router must not take a vehicle's place
        generic.heartbeat()
        v7.position(10, 99.0)  # before its heartbeat: nobody's vehicle yet, dropped
        await asyncio.sleep(0.05)
        v7.heartbeat()
        await _until(lambda: sessions[0].target is not None)
        v3.heartbeat()
        await _until(lambda: sessions[1].target is not None)
        assert sessions[0].target == (7, 1) and sessions[1].target == (3, 1)
        v7.position(20, 1.0)
        v3.position(20, 2.0)
        await _until(lambda: sessions[0].has_position and sessions[1].has_position)
        table = sessions[0].table
        assert table.local[0, 0] == 1.0 and table.local[1, 0] == 2.0
        stranger.heartbeat()  # a third vehicle on a two-vehicle link: reported, never flown
        await _until(lambda: any(kind == "foreign_vehicle" for kind, _ in events))
        assert [d["sysid"] for kind, d in events if kind == "foreign_vehicle"] == [9]
        sessions[1].send_setpoint((0.5, 0.0, 0.0))
        sessions[0].send_setpoint((-0.5, 0.0, 0.0))
        await asyncio.sleep(0.1)
        got3 = [m for m in v3.received() if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"]
        got7 = [m for m in v7.received() if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"]
        assert [(m.target_system, m.vx) for m in got3] == [(3, 0.5)]
        assert [(m.target_system, m.vx) for m in got7] == [(7, -0.5)]
        assert not [m for m in stranger.received() if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"]
        link = next(iter(transport.shared.links.values()))
        assert link.dropped["unclaimed_sysid"] >= 3  # the GCS and generic heartbeats, the early position
    finally:
        for s in sessions:
            s.close()
        for v in (v7, v3, gcs, generic, stranger):
            v.close()
    assert not transport.shared.links  # the socket closes with its last vehicle


async def test_listed_sysids_take_their_own_slots_whatever_the_order() -> None:
    port = _free_udp_port()
    transport = NetworkTransport()
    sessions, events = _sessions(parse_url(f"udpin://127.0.0.1:{port}?sysid=5,2"), transport)
    for s in sessions:
        await s.open()
    v2, v5, v4 = UdpVehicle(2, port), UdpVehicle(5, port), UdpVehicle(4, port)
    try:
        v4.heartbeat()  # not listed: takes no slot (no slot is claimed yet, so it is only counted)
        v2.heartbeat()
        v5.heartbeat()
        await _until(lambda: all(s.target is not None for s in sessions))
        assert [s.target[0] for s in sessions] == [5, 2]
        v4.heartbeat()
        await _until(lambda: any(kind == "foreign_vehicle" for kind, _ in events))
    finally:
        for s in sessions:
            s.close()
        for v in (v2, v5, v4):
            v.close()


async def test_serial_link_on_a_pty_carries_two_vehicles() -> None:
    master, slave = os.openpty()
    tty.setraw(master)
    os.set_blocking(master, False)
    device = os.ttyname(slave)
    transport = NetworkTransport()
    sessions, _ = _sessions(parse_url(f"serial://{device}:57600?count=2"), transport)
    try:
        for s in sessions:
            await s.open()
        radio = [MavCodec(sysid=sid, compid=1) for sid in (1, 2)]
        stream = b"".join(c.encode(c.mav.heartbeat_encode(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, 0, 0, 0))
                          for c in radio)
        stream += radio[1].encode(radio[1].mav.local_position_ned_encode(5, 3.0, 0, 0, 0, 0, 0))
        for k in range(0, len(stream), 11):  # a radio delivers bytes, not frames
            os.write(master, stream[k:k + 11])
            await asyncio.sleep(0.005)
        await _until(lambda: all(s.target is not None for s in sessions) and sessions[1].has_position)
        assert [s.target[0] for s in sessions] == [1, 2] and sessions[0].table.local[1, 0] == 3.0
        sessions[1].send_setpoint((1.5, 0.0, 0.0))
        data = b""
        for _ in range(200):
            try:
                data += os.read(master, 4096)
            except BlockingIOError:
                pass
            if data:
                break
            await asyncio.sleep(0.01)
        msgs = MavCodec(sysid=0, compid=0).decode(data)
        assert [(m.get_type(), m.target_system, m.vx) for m in msgs] == [("SET_POSITION_TARGET_LOCAL_NED", 2, 1.5)]
    finally:
        for s in sessions:
            s.close()
        os.close(master)
        os.close(slave)


async def test_serial_device_missing_is_one_line() -> None:
    from dgf_mav.errors import LinkError

    transport = NetworkTransport()
    with pytest.raises(LinkError, match="cannot open serial port") as err:
        await transport.open(parse_url("serial:///dev/does-not-exist-dgf:57600")[0], lambda data: None)
    assert "\n" not in str(err.value)
