"""The estimator error model: vehicles fly their estimate, the truth drifts, SIH-style truth streams.

Over real UDP with the product's codec: what the vehicle reports (LOCAL_POSITION_NED) against
where the physics has it (the swarm's state, and HIL_STATE_QUATERNION on the wire).
"""
from __future__ import annotations

import math

import numpy as np
import pymap3d
import pytest
from pymavlink.dialects.v20 import common as mavlink

from dgf_mav.analysis.report_bias import report_bias
from mock_autopilot import MockSwarm
from mock_autopilot.estimate import PRESETS, EstimateError, parse_estimate_error
from tests.mock.conftest import FAST_BOOT, offboard_climb

M = mavlink
SCALE = 2.0


async def test_the_truth_streams_apart_from_the_estimate_by_the_error_model(ports, client_factory) -> None:
    base, local = ports(1)
    async with MockSwarm(count=1, base_port=base, local_port_base=local, boot=FAST_BOOT, time_scale=SCALE,
                         estimate_error="px4_sih", seed=3) as swarm:
        c = await client_factory(base, vehicle_port=local)
        await c.wait("HEARTBEAT")
        ack = await c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, 50_000)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        task = await offboard_climb(swarm, c, (0.0, 0.0, -1.0), above_m=2.0)  # no horizontal velocity asked
        origin = swarm.frames.spawn_lla[0]
        try:
            gaps, dv = [], []
            t_end = swarm.sim_time + 12.0
            while swarm.sim_time < t_end:
                # a truth sample and the estimate sent right after it (both 20-50 Hz, 200 Hz physics)
                hil = await c.wait("HIL_STATE_QUATERNION", since=len(c.messages["HIL_STATE_QUATERNION"]), timeout=5)
                lpos = await c.wait("LOCAL_POSITION_NED", since=len(c.messages["LOCAL_POSITION_NED"]), timeout=5)
                n, e, _d = pymap3d.geodetic2ned(hil.lat * 1e-7, hil.lon * 1e-7, hil.alt * 1e-3, *origin)
                gaps.append(math.hypot(lpos.x - n, lpos.y - e))
                dv.append((lpos.vx - hil.vx / 100, lpos.vy - hil.vy / 100))
        finally:
            task.cancel()
    # Decimetres apart, as PX4 SIH's estimate is from its truth; never metres.
    assert 0.1 < max(gaps) < 1.5, max(gaps)
    assert 0.03 < np.std(dv) < 0.5, np.std(dv)
    # The estimate is what the vehicle flies: the physics' own state.
    truth_now = swarm.frames.true_lla(0)
    assert truth_now != swarm.frames.lla(0)


async def test_without_an_error_model_there_is_no_truth_stream(ports, client_factory) -> None:
    base, local = ports(1)
    async with MockSwarm(count=1, base_port=base, local_port_base=local, boot=FAST_BOOT, time_scale=SCALE) as swarm:
        c = await client_factory(base, vehicle_port=local)
        await c.wait("HEARTBEAT")
        await c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, 50_000)
        lpos = await c.wait("LOCAL_POSITION_NED", timeout=5)
        await swarm.wait_for(lambda: swarm.sim_time > 2.0, timeout=10, what="two simulated seconds")
        assert "HIL_STATE_QUATERNION" not in c.messages
        truth = swarm.state(0).local_position
        assert (lpos.x, lpos.y) == pytest.approx(truth[:2], abs=0.05)


@pytest.mark.parametrize("text", ["px4", "0.2", "0.2,nan", "-1,0.2", "0.2,0.2,0", "a,b", "0.2,0.2,2,5",
                                  "0.2,0.2,2,0.1,9"])
def test_bad_estimate_error_is_a_one_line_error(text: str) -> None:
    with pytest.raises(ValueError) as err:
        parse_estimate_error(text)
    assert "\n" not in str(err.value) and text in str(err.value)


def test_presets_and_explicit_values() -> None:
    assert not PRESETS["none"].active and PRESETS["px4_sih"].active
    assert parse_estimate_error("0.1,0.3,4") == EstimateError(0.1, 0.3, 4.0)
    assert parse_estimate_error("0.1,0.3,4,0.2") == EstimateError(0.1, 0.3, 4.0, 0.2)
    assert PRESETS["px4_sih"].report_bias_ms > 0 and EstimateError(report_bias_ms=0.2).active


async def test_the_report_bias_makes_the_reported_velocity_disagree_with_the_reported_position(
        ports, client_factory) -> None:
    """PX4 SIH's estimator reports a velocity its own position does not follow; the mock's px4_sih
    model does too: LOCAL_POSITION_NED's velocity minus the rate of its position, over 1 s,
    spreads by the report bias (0.2 m/s), where a consistent estimate gives ~0."""
    base, local = ports(1)
    async with MockSwarm(count=1, base_port=base, local_port_base=local, boot=FAST_BOOT, time_scale=SCALE,
                         estimate_error="px4_sih", seed=5) as swarm:
        c = await client_factory(base, vehicle_port=local)
        await c.wait("HEARTBEAT")
        task = await offboard_climb(swarm, c, (0.0, 0.0, -1.0), above_m=2.0)
        try:
            start = len(c.messages["LOCAL_POSITION_NED"])
            await swarm.wait_for(lambda: swarm.sim_time > 25.0, timeout=60, what="25 simulated seconds")
        finally:
            task.cancel()
    rows = np.array([(m.time_boot_ms / 1e3, m.x, m.y, m.vx, m.vy) for _, m in c.messages["LOCAL_POSITION_NED"][start:]])
    rows = rows[np.unique(rows[:, 0], return_index=True)[1]]
    bias = report_bias(rows[:, 0], rows[:, 1:3], rows[:, 3:5])
    spread = float(np.std(bias))
    assert 0.08 < spread < 0.4, spread
    # Flying the report: holding zero reported velocity, the vehicle really moves (by its position).
    assert np.ptp(rows[:, 1]) + np.ptp(rows[:, 2]) > 0.3
