"""Low battery: a vehicle that reports less than ``safety.min_battery_pct`` is taken out of the
game and told to hold where it is; the others fly on around it. Real UDP, the mock's own
SYS_STATUS battery figure, judged on what the mock vehicle itself is doing."""
from __future__ import annotations

import asyncio
import json
from pathlib import Path

import pytest

from dgf_mav.flight.flight import Flight, FlightOptions
from dgf_mav.link.ports import free_udp_block
from dgf_mav.link.urls import Endpoint
from dgf_mav.mission import load_mission
from mock_autopilot.swarm import MockSwarm

ROOT = Path(__file__).resolve().parents[2]
SCALE = 2.0  # flight and mock share this process; at 4x a 0.27 s pause of the host already reads as a stall (1 CI run in 3)
N = 3
LOW = 1  # the vehicle whose battery runs down


@pytest.mark.slow
@pytest.mark.timeout(300)
async def test_a_vehicle_running_low_is_held_out_of_the_game_and_the_others_finish(tmp_path: Path) -> None:
    mission = load_mission(ROOT / "missions" / "two_holes.yaml").with_overrides(
        **{"swarm.count": N, "safety.min_battery_pct": 50.0})
    base = free_udp_block(2 * N)
    swarm = MockSwarm(count=N, base_port=base, local_port_base=base + N, mission=mission, time_scale=SCALE,
                      responses="ideal")
    flight = Flight(mission, [Endpoint("udpin", "127.0.0.1", base + i) for i in range(N)],
                    options=FlightOptions(time_scale=SCALE, predictor="lag"), out_dir=tmp_path / "run")
    async with swarm:
        swarm.vehicles[LOW].battery_drain = 2.5  # % per mission second armed: below 50 % after 20 s
        metrics = await asyncio.wait_for(flight.run(), 240)
        state = swarm.state(LOW)
        assert state.armed and state.mode_name == "AUTO.LOITER", state.mode_name  # held, not landed in the swarm
    events = [json.loads(line) for line in (tmp_path / "run" / "events.jsonl").read_text().splitlines()]
    low = [e for e in events if e["kind"] == "battery_low"]
    assert low and low[0]["uav"] == LOW and low[0]["battery_pct"] < 50, low
    assert {"uav": LOW, "reason": "battery_low"} in metrics["excluded"]
    assert metrics["collisions"] == 0 and metrics["wall_crashes"] == 0
    assert metrics["passed"] == N - 1  # the other two went through
