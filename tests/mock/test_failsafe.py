"""Offboard loss: out of OFFBOARD within COM_OF_LOSS_T, then what COM_OBL_RC_ACT says (as measured on PX4 SITL)."""
from __future__ import annotations


from pymavlink.dialects.v20 import common as mavlink

from mock_autopilot import MockSwarm
from tests.mock.conftest import FAST_BOOT, offboard_climb

M = mavlink
SCALE = 2.0


async def _fly_offboard(swarm, c):
    (await offboard_climb(swarm, c, (0.0, 0.0, -2.0), above_m=4.0)).cancel()
    return swarm.sim_time


async def test_default_action_descends_lands_disarms(ports, client_factory):
    base, local = ports(1)
    async with MockSwarm(count=1, base_port=base, local_port_base=local, boot=FAST_BOOT, time_scale=SCALE) as swarm:
        c = await client_factory(base, vehicle_port=local)
        await c.wait("HEARTBEAT")
        t_stop = await _fly_offboard(swarm, c)
        await swarm.wait_for(lambda: swarm.vehicles[0].mode_name != "OFFBOARD", timeout=5, what="failsafe")
        delay = swarm.sim_time - t_stop
        assert 0.9 <= delay <= 1.3, f"failsafe after {delay:.2f} s of simulated time, PX4 takes ~1.0 s"
        assert swarm.vehicles[0].mode_name == "POSCTL"
        hb = await c.wait("HEARTBEAT", lambda m: m.custom_mode == 0x00030000, timeout=5)
        assert hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        await c.wait("STATUSTEXT", lambda m: "Failsafe" in m.text, timeout=5)
        # Descends at ~0.85 m/s without RC (steady state after the 0.2 s velocity lag).
        lpos = await c.wait("LOCAL_POSITION_NED", lambda m: abs(m.vz - 0.85) < 0.03, timeout=5)
        assert abs(lpos.vx) < 0.2 and abs(lpos.vy) < 0.2
        await swarm.wait_for(lambda: not swarm.vehicles[0].armed, timeout=30, what="land and disarm")
        assert swarm.vehicles[0].landed
        # As measured on PX4: after disarming it reports OFFBOARD (the user's mode) again.
        await c.wait("HEARTBEAT", lambda m: m.custom_mode == 0x00060000 and not m.base_mode & 128, timeout=5)


async def test_hold_action_keeps_altitude_at_rest(ports, client_factory):
    base, local = ports(1)
    async with MockSwarm(count=1, base_port=base, local_port_base=local, boot=FAST_BOOT, time_scale=SCALE) as swarm:
        c = await client_factory(base, vehicle_port=local)
        await c.wait("HEARTBEAT")
        swarm.vehicles[0].params.values["COM_OBL_RC_ACT"] = 5
        t_stop = await _fly_offboard(swarm, c)
        await swarm.wait_for(lambda: swarm.vehicles[0].mode_name != "OFFBOARD", timeout=5, what="failsafe")
        assert swarm.sim_time - t_stop <= 1.3
        assert swarm.vehicles[0].mode_name == "AUTO.LOITER"
        await swarm.wait_for(lambda: max(map(abs, swarm.state(0).velocity)) < 0.05, timeout=10, what="at rest")
        z = swarm.state(0).local_position[2]
        assert z < -4.0
        t0 = swarm.sim_time
        await swarm.wait_for(lambda: swarm.sim_time > t0 + 3.0, timeout=10, what="3 s of hold")
        assert abs(swarm.state(0).local_position[2] - z) < 0.05
        assert swarm.vehicles[0].armed
