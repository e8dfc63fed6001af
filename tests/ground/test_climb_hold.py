"""The climb-out holds every vehicle over its spawn point, also on a vehicle whose estimator
reports a biased velocity (PX4 SIH's, reproduced by the mock's report bias).

Why it matters: the swarm spawns 2.5-3 m apart, and the game starts from wherever the climb
left it. A proportional hold settles bias/kp off its anchor; at the former kp 0.5 that was
0.9 m on real PX4 and, on the mock with PX4 SIH's report bias, a pair 1.6 m apart (a
collision) when the game began. Real UDP, the in-process mock and the real flight.
"""
import asyncio
import time

import numpy as np
import pytest

from dgf_mav.flight.flight import Flight, FlightOptions
from dgf_mav.link.urls import Endpoint
from dgf_mav.mission import load_mission
from mock_autopilot.estimate import EstimateError
from mock_autopilot.swarm import MockSwarm

from .conftest import IN_PROCESS_SCALE, MISSIONS, free_udp_base

pytestmark = pytest.mark.slow
N = 4
BIAS = EstimateError(report_bias_ms=0.25, report_bias_s=60.0)  # PX4 SIH's size, held through the climb


async def test_climb_out_ends_within_half_a_metre_of_every_spawn_point_despite_a_report_bias(tmp_path) -> None:
    mission = load_mission(MISSIONS / "two_holes.yaml")
    base = free_udp_base(N)
    swarm = MockSwarm(count=N, base_port=base, local_port_base=base + N, mission=mission,
                      time_scale=IN_PROCESS_SCALE, estimate_error=BIAS, seed=11)
    flight = Flight(mission, [Endpoint("udpin", "127.0.0.1", base + i) for i in range(N)],
                    options=FlightOptions(time_scale=IN_PROCESS_SCALE), out_dir=tmp_path / "run")
    async with swarm:
        run = asyncio.create_task(flight.run())
        deadline = time.monotonic() + 120
        while flight.phase != "dgf":
            assert not run.done(), run.result() if run.done() else None
            assert time.monotonic() < deadline, f"no DGF phase within 120 s (phase {flight.phase})"
            await asyncio.sleep(0.02)
        reported = flight.table.snapshot().ned[:, :2]
        biases = np.linalg.norm(swarm.estimator.report_bias[:, :2], axis=1)
        flight.abort("test over")
        await asyncio.wait_for(run, 60)
    drift = np.linalg.norm(reported - flight.anchor, axis=1)
    assert biases.max() > 0.4, biases  # a bias a proportional hold leaves 0.4 m off and more
    assert drift.max() < 0.5, (drift, biases)
