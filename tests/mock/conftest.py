"""Shared helpers for the mock autopilot tests: free UDP ports and a tiny MAVLink client.

Every test uses its own random free ports (never 14540) so the suite runs next to others.
The client speaks through real UDP sockets on 127.0.0.1 with the product's codec, and waits
on conditions with generous timeouts instead of sleeping.
"""
from __future__ import annotations

import asyncio
import time
from collections import defaultdict
from collections.abc import Callable
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from dgf_mav.link.codec import DISABLED, MavCodec, SigningConfig
from dgf_mav.link.ports import free_udp_block
from mock_autopilot import BootTiming

FAST_BOOT = BootTiming(telemetry=0.05, heartbeat=0.1, ready=0.3)


def free_port_block(n: int) -> int:
    """First port of ``n`` consecutive UDP ports that are free now (in 20000-60000)."""
    return free_udp_block(n)


@pytest.fixture
def ports() -> Callable[[int], tuple[int, int]]:
    """``ports(n) -> (base_port, local_port_base)``, both free blocks of n."""

    def make(n: int) -> tuple[int, int]:
        base = free_port_block(n)
        local = free_port_block(n)
        while abs(local - base) < n:
            local = free_port_block(n)
        return base, local

    return make


class _Proto(asyncio.DatagramProtocol):
    def __init__(self, client: "MavClient") -> None:
        self.client = client

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:  # type: ignore[override]
        self.client._on_datagram(data, addr)


class MavClient:
    """A ground-station end of one vehicle link: bound where the vehicle sends (base + i)."""

    def __init__(self, port: int, *, vehicle_port: int, signing: SigningConfig = DISABLED) -> None:
        self.port = port
        self.vehicle_addr = ("127.0.0.1", vehicle_port)
        self.codec = MavCodec(sysid=245, compid=190, signing=signing)
        self.messages: dict[str, list[tuple[float, mavlink.MAVLink_message]]] = defaultdict(list)
        self.datagrams = 0
        self.transport: asyncio.DatagramTransport | None = None
        self._event = asyncio.Event()

    async def open(self) -> "MavClient":
        loop = asyncio.get_running_loop()
        self.transport, _ = await loop.create_datagram_endpoint(
            lambda: _Proto(self), local_addr=("127.0.0.1", self.port)
        )
        return self

    def close(self) -> None:
        if self.transport is not None:
            self.transport.close()

    def _on_datagram(self, data: bytes, addr: tuple[str, int]) -> None:
        self.datagrams += 1
        now = time.monotonic()
        for msg in self.codec.decode(data):
            self.messages[msg.get_type()].append((now, msg))
        self._event.set()

    def send(self, msg: mavlink.MAVLink_message) -> None:
        assert self.transport is not None
        self.transport.sendto(self.codec.encode(msg), self.vehicle_addr)

    def send_raw(self, data: bytes) -> None:
        assert self.transport is not None
        self.transport.sendto(data, self.vehicle_addr)

    def clear(self, kind: str | None = None) -> None:
        if kind is None:
            self.messages.clear()
        else:
            self.messages.pop(kind, None)

    def last(self, kind: str) -> mavlink.MAVLink_message | None:
        got = self.messages.get(kind)
        return got[-1][1] if got else None

    async def wait(
        self,
        kind: str,
        condition: Callable[[mavlink.MAVLink_message], bool] = lambda m: True,
        *,
        timeout: float = 10.0,
        since: int = 0,
    ) -> mavlink.MAVLink_message:
        """First message of ``kind`` (index >= ``since``) satisfying ``condition``."""
        deadline = time.monotonic() + timeout
        seen = since
        while True:
            got = self.messages.get(kind, [])
            for _t, msg in got[seen:]:
                if condition(msg):
                    return msg
            seen = max(seen, len(got))
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise TimeoutError(f"no {kind} matching the condition within {timeout} s")
            self._event.clear()
            try:
                await asyncio.wait_for(self._event.wait(), timeout=min(remaining, 0.2))
            except asyncio.TimeoutError:
                pass

    async def command(
        self, command: int, *params: float, target: int = 1, timeout: float = 10.0, use_int: bool = False
    ) -> mavlink.MAVLink_message:
        """Send COMMAND_LONG (or COMMAND_INT) and wait for its COMMAND_ACK."""
        p = list(params) + [0.0] * (7 - len(params))
        start = len(self.messages.get("COMMAND_ACK", []))
        if use_int:
            msg = mavlink.MAVLink_command_int_message(
                target, 1, mavlink.MAV_FRAME_GLOBAL, command, 0, 0, *p[:4], int(p[4]), int(p[5]), p[6]
            )
        else:
            msg = mavlink.MAVLink_command_long_message(target, 1, command, 0, *p)
        self.send(msg)
        return await self.wait("COMMAND_ACK", lambda m: m.command == command, timeout=timeout, since=start)

    def velocity_setpoint(self, vn: float, ve: float, vd: float, *, target: int = 1) -> None:
        self.send(
            mavlink.MAVLink_set_position_target_local_ned_message(
                0, target, 1, mavlink.MAV_FRAME_LOCAL_NED, 0x0DC7, 0, 0, 0, vn, ve, vd, 0, 0, 0, 0, 0
            )
        )


@pytest.fixture
async def client_factory():
    """``await client_factory(port, vehicle_port=..., signing=...)``; closed at teardown."""
    made: list[MavClient] = []

    async def make(port: int, *, vehicle_port: int, signing: SigningConfig = DISABLED) -> MavClient:
        client = await MavClient(port, vehicle_port=vehicle_port, signing=signing).open()
        made.append(client)
        return client

    yield make
    for client in made:
        client.close()


async def stream_setpoints(client: MavClient, v: tuple[float, float, float], *, hz: float = 20.0) -> None:
    """Send velocity setpoints forever (cancel the task to stop: that is the offboard loss)."""
    while True:
        client.velocity_setpoint(*v)
        await asyncio.sleep(1.0 / hz)


async def _accepted(client: MavClient, command: int, *params: float, attempts: int = 5) -> None:
    """``command`` ACCEPTED, resent as a ground station resends an unanswered command: these
    helpers set a vehicle up for a test of something else, and one CI run once waited 10 s for
    the ACK of an OFFBOARD request (cause not found; a lone datagram lost on a loaded host)."""
    for _ in range(attempts):
        try:
            ack = await client.command(command, *params, timeout=2.0)
        except TimeoutError:
            continue
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED, ack
        return
    raise TimeoutError(f"no COMMAND_ACK for command {command} after {attempts} sends")


async def offboard_climb(swarm: Any, client: MavClient, v: tuple[float, float, float], *, above_m: float,
                         hz: float = 25.0) -> asyncio.Task:
    """Vehicle 0 streaming velocity ``v``, in OFFBOARD, armed and above ``above_m``; the stream's
    task is returned (cancel it for an offboard loss)."""
    await swarm.wait_for(lambda: swarm.vehicles[0].ready(swarm.sim_time), timeout=5, what="ready")
    task = asyncio.create_task(stream_setpoints(client, v, hz=hz))
    await swarm.wait_for(lambda: swarm.vehicles[0].offboard_signal(swarm.sim_time), timeout=5, what="stream")
    await _accepted(client, mavlink.MAV_CMD_DO_SET_MODE, 1, 6, 0)
    await _accepted(client, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    await swarm.wait_for(lambda: swarm.state(0).local_position[2] < -above_m, timeout=20, what=f"climb to {above_m:g} m")
    return task
