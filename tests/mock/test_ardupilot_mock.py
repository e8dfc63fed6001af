"""ArduCopter personality over real UDP: quiet until asked, GUIDED readiness, takeoff, GUID_TIMEOUT."""
from __future__ import annotations

import asyncio
import math

from pymavlink.dialects.v20 import common as mavlink

from mock_autopilot import BootTiming, MockSwarm
from tests.mock.conftest import stream_setpoints

M = mavlink
GUIDED, LOITER, LAND, BRAKE = 4, 5, 9, 17
SCALE = 4.0
BOOT = BootTiming(telemetry=0.05, heartbeat=0.1, ready=2.0)  # position estimate after 2 s simulated


async def _ardu(ports, client_factory, **kw):
    base, local = ports(1)
    swarm = MockSwarm(count=1, base_port=base, local_port_base=local, autopilot="ardupilot", time_scale=SCALE,
                      boot=kw.pop("boot", BOOT), **kw)
    await swarm.start()
    client = await client_factory(base, vehicle_port=local)
    return swarm, client


async def _guided_when_ready(c) -> int:
    """Retry GUIDED as a ground station must; returns how many refusals came first."""
    refusals = 0
    while True:
        ack = await c.command(M.MAV_CMD_DO_SET_MODE, 1, GUIDED)
        if ack.result == M.MAV_RESULT_ACCEPTED:
            return refusals
        assert ack.result in (M.MAV_RESULT_FAILED, M.MAV_RESULT_TEMPORARILY_REJECTED)
        refusals += 1
        await asyncio.sleep(0.05)


async def test_sends_only_heartbeat_and_timesync_until_streams_are_requested(ports, client_factory):
    swarm, c = await _ardu(ports, client_factory, boot=BootTiming(telemetry=0.05, heartbeat=0.1, ready=0.2))
    try:
        hb = await c.wait("HEARTBEAT")
        assert hb.autopilot == M.MAV_AUTOPILOT_ARDUPILOTMEGA and hb.type == M.MAV_TYPE_QUADROTOR
        assert hb.custom_mode == 0 and hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED  # STABILIZE
        await c.wait("HEARTBEAT", since=len(c.messages["HEARTBEAT"]) + 2, timeout=10)  # 3+ s simulated
        # Status texts are not a stream: ArduCopter sends them (EKF origin, ...) to every link unasked.
        assert set(c.messages) <= {"HEARTBEAT", "TIMESYNC", "STATUSTEXT"}, sorted(c.messages)
        ack = await c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 1e6 / 20)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        await c.wait("LOCAL_POSITION_NED")
        assert "SYS_STATUS" not in c.messages
        c.send(M.MAVLink_request_data_stream_message(1, 1, M.MAV_DATA_STREAM_EXTENDED_STATUS, 2, 1))
        await c.wait("SYS_STATUS")
        ack = await c.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        await c.wait("GPS_GLOBAL_ORIGIN")
    finally:
        await swarm.stop()


async def test_guided_refused_until_ready_then_takeoff_velocity_and_guid_timeout(ports, client_factory):
    swarm, c = await _ardu(ports, client_factory)
    v = swarm.vehicles[0]
    try:
        await c.wait("HEARTBEAT")
        # As real ArduCopter: disarmed, any mode is accepted; arming in GUIDED waits for position.
        ack = await c.command(M.MAV_CMD_DO_SET_MODE, 1, GUIDED)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        await c.wait("HEARTBEAT", lambda m: m.custom_mode == GUIDED)
        ack = await c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert ack.result == M.MAV_RESULT_FAILED and not v.armed
        await c.wait("STATUSTEXT", lambda m: m.text.startswith("Arm: "))
        await swarm.wait_for(lambda: v.ready(swarm.sim_time), timeout=10, what="position estimate")
        # On the ground, disarmed: takeoff is refused and setpoints move nothing.
        assert (await c.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, 0, 0, 5.0)).result == M.MAV_RESULT_FAILED
        assert (await c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)).result == M.MAV_RESULT_ACCEPTED
        climb = asyncio.create_task(stream_setpoints(c, (0.0, 0.0, -1.5)))
        await swarm.wait_for(lambda: v.counters["setpoint_on_ground"] >= 10, timeout=10, what="setpoints on ground")
        climb.cancel()
        assert v.landed, "velocity setpoints alone must not take ArduCopter off"
        ack = await c.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, 0, 0, 5.0)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        await swarm.wait_for(lambda: -swarm.state(0).local_position[2] > 4.8, timeout=30, what="takeoff altitude")
        assert swarm.state(0).mode == GUIDED
        # Velocity setpoints fly it; stopping them leaves it braking to a hover in GUIDED.
        north = asyncio.create_task(stream_setpoints(c, (2.0, 0.0, 0.0), hz=10))
        await swarm.wait_for(lambda: swarm.state(0).local_position[0] > 5.0, timeout=30, what="5 m north")
        north.cancel()
        await swarm.wait_for(lambda: v.counters["guided_timeout"] == 1, timeout=30, what="GUID_TIMEOUT")
        await swarm.wait_for(lambda: math.hypot(*swarm.state(0).velocity) < 0.05, timeout=30, what="at rest")
        s = swarm.state(0)
        assert s.mode == GUIDED and s.armed and -s.local_position[2] > 4.5
        # Hold in BRAKE, then LAND disarms on touchdown.
        assert (await c.command(M.MAV_CMD_DO_SET_MODE, 1, BRAKE)).result == M.MAV_RESULT_ACCEPTED
        assert (await c.command(M.MAV_CMD_DO_SET_MODE, 1, LAND)).result == M.MAV_RESULT_ACCEPTED
        await c.wait("HEARTBEAT", lambda m: m.custom_mode == LAND)
        await swarm.wait_for(lambda: not v.armed, timeout=60, what="disarm after landing")
        assert v.landed
    finally:
        await swarm.stop()


async def test_disarms_itself_when_armed_on_the_ground_without_takeoff(ports, client_factory):
    swarm, c = await _ardu(ports, client_factory, boot=BootTiming(telemetry=0.05, heartbeat=0.1, ready=0.2))
    v = swarm.vehicles[0]
    try:
        await c.wait("HEARTBEAT")
        await _guided_when_ready(c)
        await swarm.wait_for(lambda: v.ready(swarm.sim_time), timeout=10, what="position estimate")
        assert (await c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)).result == M.MAV_RESULT_ACCEPTED
        await swarm.wait_for(lambda: not v.armed, timeout=30, what="DISARM_DELAY")
        assert v.counters["disarm_auto_disarm"] == 1
    finally:
        await swarm.stop()
