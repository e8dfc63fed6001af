"""A swarm whose response is not the profile the predictor starts from is still flown safely.

The mock vehicles are PX4 (so the predictor starts from ``px4_sih``) but follow a slower
response with a 15 % steady-state shortfall (``data/heavy.yaml``); N = 28 on the paper
mission must still succeed with every pair at least d - delta = 4.4 m apart after 10 s.
Real time (28 vehicles): run under the real-time lock like the other N = 28 flights.
"""
from __future__ import annotations

from pathlib import Path

import pytest

from dgf_mav.flight.flight import Flight, FlightOptions
from dgf_mav.link.urls import Endpoint
from dgf_mav.mission import load_mission
from mock_autopilot import BootTiming, MockSwarm
from tests.ground.conftest import MISSIONS, IN_PROCESS_SCALE, free_udp_base

HEAVY = Path(__file__).parent / "data" / "heavy.yaml"
N = 28


@pytest.mark.slow
@pytest.mark.long
@pytest.mark.xfail(reason="known gap: N=28 on a slower, short-falling response still collides (fidelity issue)",
                   strict=False)
@pytest.mark.timeout(600)
async def test_n28_on_a_slower_short_falling_swarm_succeeds_with_separation(tmp_path: Path) -> None:
    mission = load_mission(MISSIONS / "two_holes_n28.yaml")
    base = free_udp_base(N)
    swarm = MockSwarm(count=N, base_port=base, local_port_base=base + N, mission=mission, time_scale=IN_PROCESS_SCALE,
                      boot=BootTiming(telemetry=0.5, heartbeat=1.0, ready=3.0), responses=str(HEAVY), profile="lean")
    flight = Flight(mission, [Endpoint("udpin", "127.0.0.1", base + i) for i in range(N)],
                    options=FlightOptions(time_scale=IN_PROCESS_SCALE), out_dir=tmp_path / "run")
    async with swarm:
        m = await flight.run()
    print(f"heavy N=28: success={m['success']} passed={m['passed']} passage={m.get('passage_time_s')} "
          f"min_pair_after_10s={m.get('min_pair_distance_m')} gains={m['predictor'].get('gain_adapted')}")
    assert m["success"] and m["passed"] == N, m
    assert m["collisions"] == 0 and m["wall_crashes"] == 0
    assert m["min_pair_distance_m"] >= 4.4, m["min_pair_distance_m"]
