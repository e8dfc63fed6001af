"""ArduCopter GUIDED targets as the real one keeps them (measured on ArduCopter SITL).

The hazard these tests pin down: a velocity + acceleration setpoint is not a velocity with
a feed-forward, it is a target whose velocity ArduCopter keeps integrating until the next
message or GUID_TIMEOUT. A controller whose stream pauses with a non-zero acceleration in
its last message speeds the vehicle up for seconds (real SITL: 1 m/s + 1 m/s², one message:
peak 4.07 m/s, 12.2 m travelled; velocity alone: 3.0 m).
"""
from __future__ import annotations

import asyncio
import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from mock_autopilot import BootTiming, MockSwarm, guided
from mock_autopilot.physics import SwarmPhysics

M = mavlink
GUIDED = 4
SCALE = 2.0  # simulated seconds per wall second: slow enough for a loaded 2-core machine
VEL_ACC, VEL, POS_VEL, ACC = 0x0C07, 0x0DC7, 0x0DC0, 0x0C3F


def _sp(mask: int, v=(0.0, 0.0, 0.0), a=(0.0, 0.0, 0.0), p=(0.0, 0.0, 0.0), frame=M.MAV_FRAME_LOCAL_NED):
    return M.MAVLink_set_position_target_local_ned_message(0, 1, 1, frame, mask, *p, *v, *a, 0.0, 0.0)


async def _airborne(ports, client_factory):
    base, local = ports(1)
    swarm = MockSwarm(count=1, base_port=base, local_port_base=local, autopilot="ardupilot", time_scale=SCALE,
                      boot=BootTiming(telemetry=0.05, heartbeat=0.1, ready=0.2))
    await swarm.start()
    c = await client_factory(base, vehicle_port=local)
    await c.wait("HEARTBEAT")
    await swarm.wait_for(lambda: swarm.vehicles[0].ready(swarm.sim_time), timeout=10, what="ready")
    assert (await c.command(M.MAV_CMD_DO_SET_MODE, 1, GUIDED)).result == M.MAV_RESULT_ACCEPTED
    assert (await c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)).result == M.MAV_RESULT_ACCEPTED
    assert (await c.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, 0, 0, 5.0)).result == M.MAV_RESULT_ACCEPTED
    await swarm.wait_for(lambda: -swarm.state(0).local_position[2] > 4.9
                         and math.hypot(*swarm.state(0).velocity) < 0.05, timeout=60, what="hover at 5 m")
    return swarm, c


async def _watch(swarm: MockSwarm, seconds: float) -> tuple[float, float, np.ndarray]:
    """Peak horizontal speed and when (simulated s from now), and the displacement after ``seconds``."""
    t0, p0 = swarm.sim_time, np.array(swarm.state(0).local_position)
    peak, when = 0.0, 0.0
    while swarm.sim_time - t0 < seconds:
        speed = math.hypot(*swarm.state(0).velocity[:2])
        if speed > peak:
            peak, when = speed, swarm.sim_time - t0
        await asyncio.sleep(0.005)
    return peak, when, np.array(swarm.state(0).local_position) - p0


async def test_one_velocity_plus_acceleration_message_keeps_speeding_up_until_guid_timeout(ports, client_factory):
    swarm, c = await _airborne(ports, client_factory)
    v = swarm.vehicles[0]
    try:
        assert (await c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED,
                                50_000)).result == M.MAV_RESULT_ACCEPTED
        c.send(_sp(VEL_ACC, v=(1.0, 0.0, 0.0), a=(1.0, 0.0, 0.0)))
        peak, when, moved = await _watch(swarm, 7.0)
        # The stored target velocity grew like 1 + t up to the timeout (real: 3.97 m/s at 3 s).
        targets = [m.vx for _t, m in c.messages["POSITION_TARGET_LOCAL_NED"]]
        assert max(targets) > 3.5
        assert peak > 3.0 and 2.5 < when < 4.5, (peak, when)
        assert moved[0] > 8.0, moved  # real SITL: 12.2 m
        assert v.counters["guided_timeout"] == 1
        await swarm.wait_for(lambda: math.hypot(*swarm.state(0).velocity) < 0.1, timeout=30, what="stopped")
        assert swarm.state(0).mode == GUIDED  # GUID_TIMEOUT stops it; it stays in GUIDED
        # The same velocity without acceleration: 1 m/s for GUID_TIMEOUT, then stop.
        c.send(_sp(VEL, v=(1.0, 0.0, 0.0)))
        peak, _when, moved = await _watch(swarm, 7.0)
        assert peak < 1.2 and 2.0 < moved[0] < 4.5, (peak, moved)  # real SITL: 0.98 m/s, 3.0 m
        assert v.counters["guided_timeout"] == 2
    finally:
        await swarm.stop()


async def test_a_stream_that_pauses_with_stale_acceleration_overshoots(ports, client_factory):
    swarm, c = await _airborne(ports, client_factory)
    try:
        v = swarm.vehicles[0]
        worst = 0.0
        t_next = swarm.sim_time
        for _ in range(20):  # 10 Hz (simulated) for 2 s: each message resets the target velocity
            c.send(_sp(VEL_ACC, v=(0.0, 1.0, 0.0), a=(0.0, 1.0, 0.0)))
            t_next += 0.1
            while swarm.sim_time < t_next:
                if v.target is not None:  # the stored target is 1 m/s + 1 m/s² x (time since the last message)
                    expected = 1.0 + (v.target_t - v.sp_times[1])
                    worst = max(worst, abs(float(swarm.physics.vel_sp[0, 1]) - expected))
                await asyncio.sleep(0.002)
        assert v.counters["setpoint_velaccel"] == 20 and worst < 1e-6, worst
        peak, _when, _moved = await _watch(swarm, 2.5)  # a pause shorter than GUID_TIMEOUT
        # Real SITL: the target stayed 1.0-1.09 m/s while streaming, the vehicle then reached 4.1 m/s.
        assert peak > 2.5, peak
    finally:
        await swarm.stop()


async def test_position_plus_velocity_target_moves_on_then_holds(ports, client_factory):
    swarm, c = await _airborne(ports, client_factory)
    try:
        p = swarm.state(0).local_position
        c.send(_sp(POS_VEL, v=(1.0, 0.0, 0.0), p=p))
        _peak, _when, moved = await _watch(swarm, 8.0)
        assert 2.5 < moved[0] < 3.6, moved  # real SITL: target 15.09 -> 18.06 m, vehicle 3.03 m
    finally:
        await swarm.stop()


async def test_acceleration_only_accelerates_then_brakes_and_bad_masks_stop(ports, client_factory):
    swarm, c = await _airborne(ports, client_factory)
    v = swarm.vehicles[0]
    try:
        c.send(_sp(ACC, a=(0.0, -1.0, 0.0)))
        peak, when, moved = await _watch(swarm, 7.0)
        assert peak > 2.0 and when > 2.0 and moved[1] < -4.0, (peak, when, moved)  # real: 2.97 m/s, -7.7 m
        await swarm.wait_for(lambda: math.hypot(*swarm.state(0).velocity) < 0.1, timeout=30, what="stopped")
        # One ignore bit (vz) ignores the whole velocity: nothing given, "input is not valid so stop".
        c.send(_sp(VEL | 0x20, v=(-1.0, 0.0, 0.0)))
        await swarm.wait_for(lambda: v.counters["invalid_setpoint"] == 1, timeout=10, what="refused")
        peak, _when, moved = await _watch(swarm, 2.0)
        assert peak < 0.1 and np.hypot(*moved[:2]) < 0.1
    finally:
        await swarm.stop()


@pytest.mark.parametrize("mask, frame, kind", [
    (VEL_ACC, M.MAV_FRAME_LOCAL_NED, "velaccel"),
    (VEL, M.MAV_FRAME_BODY_NED, "velaccel"),
    (POS_VEL, M.MAV_FRAME_LOCAL_OFFSET_NED, "posvelaccel"),
    (0x0DF8, M.MAV_FRAME_LOCAL_NED, "pos"),
    (ACC, M.MAV_FRAME_LOCAL_NED, "accel"),
    (VEL_ACC | 0x200, M.MAV_FRAME_LOCAL_NED, None),  # force set with acceleration
    (0x0C38, M.MAV_FRAME_LOCAL_NED, None),  # position + acceleration, no velocity
    (0x0FFF, M.MAV_FRAME_LOCAL_NED, None),  # nothing given
    (VEL, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, None),  # frame not supported
])
def test_mask_and_frame_pick_arducopters_controller(mask, frame, kind):
    ph = SwarmPhysics(1)
    ph.pos[0] = (10.0, 20.0, -5.0)
    ph.yaw[0] = math.pi / 2  # facing east
    t = guided.parse(_sp(mask, v=(1.0, 0.0, 0.0), a=(0.5, 0.0, 0.0), p=(1.0, 2.0, -1.0), frame=frame), ph, 0)
    assert (t.kind if t else None) == kind
    if t is None:
        return
    if frame == M.MAV_FRAME_BODY_NED:
        assert t.vel == pytest.approx((0.0, 1.0, 0.0), abs=1e-9)  # body forward = east
    if frame == M.MAV_FRAME_LOCAL_OFFSET_NED:
        assert t.pos == pytest.approx((11.0, 22.0, -6.0))
    t.advance(0.5)
    if kind == "velaccel" and mask == VEL_ACC:
        assert t.vel[0] == pytest.approx(1.25)
    if kind == "posvelaccel":
        assert t.pos[0] == pytest.approx(11.5) and t.vel[0] == pytest.approx(1.0)
    t.expire()
    assert not t.vel.any() and not t.acc.any()


def test_non_finite_values_are_refused_not_flown():
    ph = SwarmPhysics(1)
    assert guided.parse(_sp(VEL_ACC, v=(math.nan, 0.0, 0.0)), ph, 0) is None
    assert guided.parse(_sp(VEL_ACC, a=(math.inf, 0.0, 0.0)), ph, 0) is None
    assert guided.parse(_sp(0x0DF8, p=(math.nan, 0.0, 0.0)), ph, 0) is None
