"""The ArduPilot path end to end: GUIDED, NAV_TAKEOFF, velocity setpoints, BRAKE; real UDP.

The success run goes through both console scripts (``mock-autopilot --autopilot ardupilot``
and ``dgf-mav fly --connect``) as a user would against ArduCopter SITL; the abort run is
in-process only so the test can read each mock vehicle's true mode and velocity.
"""
import asyncio
import math
import subprocess
import sys
import time

import pytest

from dgf_mav.flight.flight import Flight, FlightOptions
from dgf_mav.link.urls import Endpoint
from dgf_mav.mission import load_mission
from mock_autopilot import BootTiming, MockSwarm

from .conftest import IN_PROCESS_SCALE, MISSIONS, ROOT, SCALE, dgf_mav, free_udp_base, metrics

pytestmark = pytest.mark.slow
N = 8
BRAKE, LOITER = 17, 5


@pytest.mark.long  # CI budget: real ArduCopter flies this path in the SITL tier (tests/sitl)
def test_two_holes_flown_on_separately_started_ardupilot_mock(tmp_path) -> None:
    base = free_udp_base(N)
    mock = subprocess.Popen(
        [sys.executable, "-m", "mock_autopilot", "--autopilot", "ardupilot", "--spawn", str(MISSIONS / "two_holes.yaml"),
         "--base-port", str(base), "--local-port-base", str(base + N), "--time-scale", str(SCALE)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        res = dgf_mav("fly", str(MISSIONS / "two_holes.yaml"), "--connect", f"udpin://127.0.0.1:{base}-{base + N - 1}",
                      "--time-scale", str(SCALE), "--out", str(tmp_path / "run"))
    finally:
        mock.terminate()
        mock.wait(10)
    assert res.returncode == 0, res.stdout + res.stderr
    m = metrics(tmp_path / "run")
    assert m["success"] and m["collisions"] == 0 and m["wall_crashes"] == 0, m
    assert m["passed"] == N


async def test_abort_leaves_every_ardupilot_vehicle_braked_in_hold(tmp_path) -> None:
    mission = load_mission(MISSIONS / "two_holes.yaml")
    base = free_udp_base(N)
    swarm = MockSwarm(count=N, base_port=base, local_port_base=base + N, mission=mission, time_scale=IN_PROCESS_SCALE,
                      autopilot="ardupilot", boot=BootTiming(telemetry=0.5, heartbeat=1.0, ready=3.0))
    flight = Flight(mission, [Endpoint("udpin", "127.0.0.1", base + i) for i in range(N)],
                    options=FlightOptions(time_scale=IN_PROCESS_SCALE), out_dir=tmp_path / "run")
    async with swarm:
        run = asyncio.create_task(flight.run())
        deadline = time.monotonic() + 90
        while not (flight.phase == "dgf" and flight.mission_t > 8.0):
            assert time.monotonic() < deadline and not run.done(), "never reached the DGF phase"
            await asyncio.sleep(0.05)
        assert max(math.hypot(*swarm.state(i).velocity[:2]) for i in range(N)) > 0.5  # it was moving
        flight.abort("test")
        result = await asyncio.wait_for(run, 60)
        await swarm.wait_for(lambda: all(math.hypot(*swarm.state(i).velocity) < 0.1 for i in range(N)),
                             timeout=30, what="every vehicle at rest")
        states = [swarm.state(i) for i in range(N)]
    assert result["aborted"] == "test" and not result["success"]
    assert all(s.mode in (BRAKE, LOITER) and s.armed and not s.landed for s in states), states


@pytest.mark.long  # CI budget: each dialect flies on its own above and on real SITL (tests/sitl)
async def test_mixed_px4_and_ardupilot_swarm_flies_two_holes(tmp_path) -> None:
    """Each vehicle gets its own dialect from its heartbeat; one loop flies them all. (Dialect
    handling on a known response; the identified responses are flown on real SITL in tests/sitl.)"""
    mission = load_mission(MISSIONS / "two_holes.yaml")
    base = free_udp_base(N)
    swarm = MockSwarm(count=N, base_port=base, local_port_base=base + N, mission=mission, time_scale=IN_PROCESS_SCALE, responses="ideal",
                      autopilot=["px4", "ardupilot"] * (N // 2), boot=BootTiming(telemetry=0.5, heartbeat=1.0, ready=3.0))
    flight = Flight(mission, [Endpoint("udpin", "127.0.0.1", base + i) for i in range(N)],
                    options=FlightOptions(time_scale=IN_PROCESS_SCALE, predictor="lag"), out_dir=tmp_path / "run")
    async with swarm:
        result = await asyncio.wait_for(flight.run(), 180)
    assert sorted({s.dialect.name for s in flight.sessions}) == ["ardupilot", "px4"]
    assert result["success"] and result["collisions"] == 0 and result["wall_crashes"] == 0, result
