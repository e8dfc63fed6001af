"""PX4 behaviour over real UDP: boot, modes, arming, offboard, commands, params, intervals."""
from __future__ import annotations

import asyncio
import math
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from mock_autopilot import BootTiming, MockSwarm
from mock_autopilot.params import encode_value
from tests.mock.conftest import FAST_BOOT, stream_setpoints

M = mavlink
LOITER = 0x03040000
OFFBOARD = 0x00060000


async def _swarm_and_client(ports, client_factory, *, count=1, **kw):
    base, local = ports(count)
    swarm = MockSwarm(count=count, base_port=base, local_port_base=local, boot=kw.pop("boot", FAST_BOOT), **kw)
    await swarm.start()
    clients = [await client_factory(base + i, vehicle_port=local + i) for i in range(count)]
    return swarm, clients


async def test_boot_sequence_heartbeat_mode_and_prearm_bit(ports, client_factory):
    boot = BootTiming(telemetry=0.3, heartbeat=0.8, ready=1.6)
    swarm, (c,) = await _swarm_and_client(ports, client_factory, boot=boot)
    try:
        t0 = time.monotonic()
        await c.wait("LOCAL_POSITION_NED", timeout=5)
        t_lpos = time.monotonic() - t0
        hb = await c.wait("HEARTBEAT", timeout=5)
        t_hb = time.monotonic() - t0
        assert t_lpos < t_hb, "PX4 streams LOCAL_POSITION_NED before its first HEARTBEAT"
        assert hb.autopilot == M.MAV_AUTOPILOT_PX4 and hb.type == M.MAV_TYPE_QUADROTOR
        assert hb.custom_mode == LOITER
        assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        assert hb.system_status == M.MAV_STATE_STANDBY
        status = await c.wait("SYS_STATUS", timeout=5)
        assert status.onboard_control_sensors_present & M.MAV_SYS_STATUS_PREARM_CHECK
        assert not status.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK
        ack = await c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert ack.result == M.MAV_RESULT_DENIED, "arming must be refused before pre-arm checks pass"
        await c.wait("SYS_STATUS", lambda m: m.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK, timeout=5)
        ack = await c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        hb = await c.wait("HEARTBEAT", lambda m: m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED, timeout=5)
        assert hb.system_status == M.MAV_STATE_ACTIVE
        assert swarm.vehicles[0].armed
        ack = await c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0)
        assert ack.result == M.MAV_RESULT_ACCEPTED and not swarm.vehicles[0].armed
    finally:
        await swarm.stop()


async def test_offboard_needs_streaming_setpoints_then_flies(ports, client_factory):
    swarm, (c,) = await _swarm_and_client(ports, client_factory)
    try:
        await swarm.wait_for(lambda: swarm.vehicles[0].ready(swarm.sim_time), timeout=5, what="ready")
        await c.wait("HEARTBEAT")
        ack = await c.command(M.MAV_CMD_DO_SET_MODE, 1, 6, 0)
        assert ack.result == M.MAV_RESULT_DENIED, "OFFBOARD without setpoints must be denied"
        c.velocity_setpoint(0, 0, 0)  # one setpoint is not a stream
        ack = await c.command(M.MAV_CMD_DO_SET_MODE, 1, 6, 0)
        assert ack.result == M.MAV_RESULT_DENIED
        task = asyncio.create_task(stream_setpoints(c, (2.0, 0.0, -1.5)))
        try:
            await swarm.wait_for(lambda: swarm.vehicles[0].offboard_signal(swarm.sim_time), timeout=5, what="stream")
            ack = await c.command(M.MAV_CMD_DO_SET_MODE, 1, 6, 0)
            assert ack.result == M.MAV_RESULT_ACCEPTED
            ack = await c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            assert ack.result == M.MAV_RESULT_ACCEPTED
            await c.wait("HEARTBEAT", lambda m: m.custom_mode == OFFBOARD and m.base_mode & 128, timeout=5)
            lpos = await c.wait("LOCAL_POSITION_NED", lambda m: m.x > 2.0 and m.z < -1.0, timeout=15)
            assert lpos.vx > 1.0 and lpos.vz < -0.5  # PX4 SIH profile: 1.4 m/s 2 s into a 2 m/s step
            state = swarm.state(0)
            assert state.mode_name == "OFFBOARD" and state.armed and not state.landed
            # Stop offboard like MAVSDK does: DO_SET_MODE(129, 4, 3) = Hold.
            ack = await c.command(M.MAV_CMD_DO_SET_MODE, 129, 4, 3)
            assert ack.result == M.MAV_RESULT_ACCEPTED
            await c.wait("HEARTBEAT", lambda m: m.custom_mode == LOITER, timeout=5)
            await swarm.wait_for(lambda: max(abs(x) for x in swarm.state(0).velocity) < 0.1, timeout=10, what="rest")
            z = swarm.state(0).local_position[2]
            await asyncio.sleep(0.5)
            assert abs(swarm.state(0).local_position[2] - z) < 0.1, "Hold keeps altitude"
            ack = await c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0)
            assert ack.result == M.MAV_RESULT_DENIED, "no disarm in the air without force"
            ack = await c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196)
            assert ack.result == M.MAV_RESULT_ACCEPTED and not swarm.vehicles[0].armed
        finally:
            task.cancel()
    finally:
        await swarm.stop()


async def test_takeoff_and_land_disarms_after_landing(ports, client_factory):
    swarm, (c,) = await _swarm_and_client(ports, client_factory, time_scale=3.0)
    try:
        await swarm.wait_for(lambda: swarm.vehicles[0].ready(swarm.sim_time), timeout=5, what="ready")
        assert (await c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)).result == M.MAV_RESULT_ACCEPTED
        ack = await c.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 488.0 + 4.0)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        await swarm.wait_for(lambda: swarm.vehicles[0].mode_name == "AUTO.LOITER" and not swarm.vehicles[0].landed,
                             timeout=20, what="takeoff done")
        assert swarm.state(0).local_position[2] == pytest.approx(-4.0, abs=0.3)
        gpi = await c.wait("GLOBAL_POSITION_INT", since=len(c.messages["GLOBAL_POSITION_INT"]), timeout=5)
        assert gpi.relative_alt == pytest.approx(4000, abs=400)
        ack = await c.command(M.MAV_CMD_NAV_LAND, use_int=True)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        ext = await c.wait("EXTENDED_SYS_STATE", lambda m: m.landed_state == M.MAV_LANDED_STATE_LANDING, timeout=5)
        assert ext is not None
        await swarm.wait_for(lambda: not swarm.vehicles[0].armed, timeout=30, what="auto-disarm")
        assert swarm.vehicles[0].landed and swarm.vehicles[0].mode_name == "AUTO.LAND"
        assert swarm.stats(0).get("disarm_landed") == 1
        # Measured on PX4 SITL: left in Land mode, the next arming is refused until Hold is selected.
        assert (await c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)).result == M.MAV_RESULT_DENIED
        assert (await c.command(M.MAV_CMD_DO_SET_MODE, 1, 4, 3)).result == M.MAV_RESULT_ACCEPTED
        assert (await c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)).result == M.MAV_RESULT_ACCEPTED
    finally:
        await swarm.stop()


async def test_requests_unsupported_and_foreign_commands(ports, client_factory):
    swarm, (c,) = await _swarm_and_client(ports, client_factory)
    try:
        await c.wait("HEARTBEAT")
        ack = await c.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        ver = await c.wait("AUTOPILOT_VERSION")
        for cap in (M.MAV_PROTOCOL_CAPABILITY_MAVLINK2, M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
                    M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED, M.MAV_PROTOCOL_CAPABILITY_MISSION_INT):
            assert ver.capabilities & cap
        await c.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION, use_int=True)
        home = await c.wait("HOME_POSITION")
        assert (home.x, home.y, home.z) == (0.0, 0.0, 0.0) and list(home.q) == [1.0, 0.0, 0.0, 0.0]
        ack = await c.command(M.MAV_CMD_DO_FENCE_ENABLE, 1)
        assert ack.result == M.MAV_RESULT_UNSUPPORTED
        # A command for sysid 7 is not ours: no ACK, counted, and it does not arm us.
        await swarm.wait_for(lambda: swarm.vehicles[0].ready(swarm.sim_time), timeout=5, what="ready")
        before = swarm.stats(0).get("foreign_target", 0)
        with pytest.raises(TimeoutError):
            await c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, target=7, timeout=1.0)
        c.velocity_setpoint(1, 0, 0, target=9)
        await swarm.wait_for(lambda: swarm.stats(0).get("foreign_target", 0) >= before + 2, timeout=5, what="count")
        assert not swarm.vehicles[0].armed
        # Broadcast target 0 is ours.
        assert (await c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, target=0)).result == M.MAV_RESULT_ACCEPTED
        # TIMESYNC: tc1 = our clock (ns since boot, simulated), ts1 echoed.
        c.send(M.MAVLink_timesync_message(0, 123456789))
        ts = await c.wait("TIMESYNC", lambda m: m.ts1 == 123456789)
        assert 0 < ts.tc1 <= swarm.sim_time * 1e9 + 1e7
        c.send(M.MAVLink_ping_message(42, 7, 0, 0))
        ping = await c.wait("PING", lambda m: m.seq == 7)
        assert ping.time_usec == 42 and ping.target_system == 245
    finally:
        await swarm.stop()


async def test_param_protocol_float_and_bytewise_int(ports, client_factory):
    swarm, (c,) = await _swarm_and_client(ports, client_factory)
    try:
        await c.wait("HEARTBEAT")
        c.send(M.MAVLink_param_request_list_message(1, 1))
        await c.wait("PARAM_VALUE", lambda m: m.param_index == m.param_count - 1)
        names = {m.param_id for _t, m in c.messages["PARAM_VALUE"]}
        assert {"COM_OF_LOSS_T", "COM_OBL_RC_ACT", "MPC_XY_VEL_MAX", "MAV_SYS_ID"} <= names
        c.send(M.MAVLink_param_request_read_message(1, 1, b"COM_OF_LOSS_T", -1))
        pv = await c.wait("PARAM_VALUE", lambda m: m.param_id == "COM_OF_LOSS_T")
        assert pv.param_value == pytest.approx(1.0) and pv.param_type == M.MAV_PARAM_TYPE_REAL32
        c.clear("PARAM_VALUE")
        c.send(M.MAVLink_param_request_read_message(1, 1, b"MAV_SYS_ID", -1))
        pv = await c.wait("PARAM_VALUE", lambda m: m.param_id == "MAV_SYS_ID")
        assert pv.param_type == M.MAV_PARAM_TYPE_INT32 and pv.param_value == encode_value(M.MAV_PARAM_TYPE_INT32, 1)
        c.clear("PARAM_VALUE")
        c.send(M.MAVLink_param_set_message(1, 1, b"COM_OBL_RC_ACT", encode_value(M.MAV_PARAM_TYPE_INT32, 5),
                                           M.MAV_PARAM_TYPE_INT32))
        await c.wait("PARAM_VALUE", lambda m: m.param_id == "COM_OBL_RC_ACT")
        assert swarm.vehicles[0].params["COM_OBL_RC_ACT"] == 5
        c.send(M.MAVLink_param_set_message(1, 1, b"MPC_XY_VEL_MAX", 3.0, M.MAV_PARAM_TYPE_REAL32))
        pv = await c.wait("PARAM_VALUE", lambda m: m.param_id == "MPC_XY_VEL_MAX")
        assert pv.param_value == 3.0 and swarm.physics.xy_vel_max[0] == 3.0
        c.send(M.MAVLink_param_set_message(1, 1, b"NO_SUCH_PARAM", 1.0, M.MAV_PARAM_TYPE_REAL32))
        await swarm.wait_for(lambda: swarm.stats(0).get("unknown_param", 0) == 1, timeout=5, what="unknown param")
    finally:
        await swarm.stop()


async def test_set_message_interval_changes_rate(ports, client_factory):
    swarm, (c,) = await _swarm_and_client(ports, client_factory)
    try:
        await c.wait("HEARTBEAT")
        gpi = M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
        ack = await c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, gpi, 200_000)  # 5 Hz
        assert ack.result == M.MAV_RESULT_ACCEPTED
        await c.command(M.MAV_CMD_GET_MESSAGE_INTERVAL, gpi)
        assert (await c.wait("MESSAGE_INTERVAL", lambda m: m.message_id == gpi)).interval_us == 200_000
        await c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, -1)
        await asyncio.sleep(0.2)
        c.clear()
        t0 = swarm.sim_time
        await asyncio.sleep(2.0)
        elapsed = swarm.sim_time - t0
        n_gpi = len(c.messages["GLOBAL_POSITION_INT"])
        assert 4.0 * elapsed - 2 <= n_gpi <= 5.0 * elapsed + 2
        assert len(c.messages["ATTITUDE"]) == 0
        assert len(c.messages["LOCAL_POSITION_NED"]) >= 25 * elapsed  # others untouched (30 Hz)
        # GPS_GLOBAL_ORIGIN is not streamed until asked for; 0 restores the default rate.
        assert len(c.messages["GPS_GLOBAL_ORIGIN"]) == 0
        await c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, gpi, 0)
        c.clear()
        await asyncio.sleep(1.0)
        assert len(c.messages["GLOBAL_POSITION_INT"]) >= 35
    finally:
        await swarm.stop()


async def test_reboot_and_kill(ports, client_factory):
    swarm, (c,) = await _swarm_and_client(ports, client_factory)
    try:
        await swarm.wait_for(lambda: swarm.vehicles[0].ready(swarm.sim_time), timeout=5, what="ready")
        assert (await c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)).result == M.MAV_RESULT_ACCEPTED
        swarm.kill(0)
        await asyncio.sleep(0.3)
        n = c.datagrams
        await asyncio.sleep(0.5)
        assert c.datagrams == n, "a killed vehicle is silent"
        swarm.reboot(0)
        assert not swarm.vehicles[0].armed
        hb = await c.wait("HEARTBEAT", lambda m: True, since=len(c.messages["HEARTBEAT"]), timeout=5)
        assert hb.custom_mode == LOITER and not hb.base_mode & 128
        lpos = await c.wait("LOCAL_POSITION_NED", since=len(c.messages["LOCAL_POSITION_NED"]))
        assert lpos.time_boot_ms < 2000, "timestamps restart at boot"
        # MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN reboots too.
        await swarm.wait_for(lambda: swarm.vehicles[0].ready(swarm.sim_time), timeout=5, what="ready")
        boot_before = swarm.vehicles[0].boot_time
        ack = await c.command(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        assert swarm.vehicles[0].boot_time > boot_before
    finally:
        await swarm.stop()
