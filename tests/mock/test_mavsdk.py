"""Conformance with the real C++ MAVSDK (native 4.x Python binding, no server process).

MAVSDK is strict about what PX4 does: it only reports a system once heartbeats arrive,
requests AUTOPILOT_VERSION/HOME_POSITION until answered, and its offboard/action calls check
the COMMAND_ACKs. Passing this is the best evidence the mock speaks PX4 as a client sees it.
"""
from __future__ import annotations

import asyncio

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync, VelocityNedYaw
from mavsdk.asyncio.plugins.telemetry import FlightMode, TelemetryAsync

from mock_autopilot import MockSwarm
from tests.mock.conftest import FAST_BOOT


async def _first_position(telemetry: TelemetryAsync):
    async for position in telemetry.subscribe_position():
        return position


async def _wait_mode(telemetry: TelemetryAsync, mode: FlightMode) -> None:
    async for current in telemetry.subscribe_flight_mode():
        if current == mode:
            return


async def test_mavsdk_discovers_arms_flies_offboard_and_holds(ports):
    count = 2
    base, local = ports(count)
    async with MockSwarm(count=count, base_port=base, local_port_base=local, boot=FAST_BOOT) as swarm:
        sdks = []
        systems = []
        try:
            for i in range(count):
                sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
                sdks.append(sdk)
                await sdk.add_any_connection(f"udpin://0.0.0.0:{base + i}")
            for sdk in sdks:
                system = await sdk.first_autopilot(timeout_s=15.0)
                assert system is not None, "MAVSDK did not discover the mock vehicle"
                systems.append(system)
            assert sorted([await s.get_system_id() for s in systems]) == [1, 2]

            for i, system in enumerate(systems):
                sysid = await system.get_system_id()
                v = sysid - 1
                telemetry, action, offboard = TelemetryAsync(system), ActionAsync(system), OffboardAsync(system)
                position = await asyncio.wait_for(_first_position(telemetry), 10)
                lat, lon, _alt = swarm.frames.spawn_lla[v]
                assert abs(position.latitude_deg - lat) < 1e-6 and abs(position.longitude_deg - lon) < 1e-6
                await swarm.wait_for(lambda: swarm.vehicles[v].ready(swarm.sim_time), timeout=10, what="ready")
                await asyncio.wait_for(action.arm(), 15)
                assert swarm.vehicles[v].armed
                await offboard.set_velocity_ned(VelocityNedYaw(1.5, 0.0, -1.0, 0.0))
                await asyncio.sleep(0.3)
                await asyncio.wait_for(offboard.start(), 15)
                await asyncio.wait_for(_wait_mode(telemetry, FlightMode.OFFBOARD), 10)
                await swarm.wait_for(lambda: swarm.state(v).local_position[0] > 1.5, timeout=15, what="moving north")
                assert swarm.vehicles[v].mode_name == "OFFBOARD"
                assert swarm.state(v).local_position[2] < -0.5
                await asyncio.wait_for(offboard.stop(), 15)  # DO_SET_MODE(129, 4, 3): Hold
                await asyncio.wait_for(_wait_mode(telemetry, FlightMode.HOLD), 10)
                assert swarm.vehicles[v].mode_name == "AUTO.LOITER"
                await asyncio.wait_for(action.land(), 15)
                await swarm.wait_for(lambda: not swarm.vehicles[v].armed, timeout=30, what="auto-disarm after land")
                async for armed in telemetry.subscribe_armed():
                    if not armed:
                        break
                # Hold before re-arming (PX4: arming is refused in Land mode), then arm and disarm.
                await asyncio.wait_for(action.hold(), 15)
                await asyncio.wait_for(action.arm(), 15)
                await asyncio.wait_for(action.disarm(), 15)
                assert not swarm.vehicles[v].armed
        finally:
            for sdk in sdks:
                sdk.destroy()
