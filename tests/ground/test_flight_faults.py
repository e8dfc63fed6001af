"""Faults and operator commands on an in-process flight against an in-process mock swarm.

Both talk real UDP on 127.0.0.1; being in one process only lets the test reach into the mock
(kill a vehicle, read its true mode and velocity) and into the flight (its API).
"""
import asyncio
import time

import numpy as np
import pytest

from dgf_mav.flight.flight import Flight, FlightOptions
from dgf_mav.link.urls import Endpoint
from dgf_mav.mission import load_mission
from mock_autopilot.swarm import MockSwarm

from .conftest import IN_PROCESS_SCALE, MISSIONS, free_udp_base

pytestmark = pytest.mark.slow
# The flight and the mock share this process and so one core: N=8 at 4x needed all of it and
# failed on a busy host; N=4 still queues at both holes. At 3x a 0.35 s host hiccup in CI was
# longer than the mock's 1 s offboard-loss timeout scaled (a stall abort): 2x leaves 0.5 s.
N = 4
SCALE = IN_PROCESS_SCALE


class Recorder:
    def __init__(self) -> None:
        self.events: list[dict] = []
        self.states: list[dict] = []

    def on_state(self, snapshot: dict) -> None:
        self.states.append(snapshot)

    def on_event(self, event: dict) -> None:
        self.events.append(event)

    def kinds(self) -> list[str]:
        return [e["kind"] for e in self.events]


async def until(condition, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        await asyncio.sleep(0.02)


def _setup(tmp_path, n: int = N):
    mission = load_mission(MISSIONS / "two_holes.yaml")
    base = free_udp_base(n)
    swarm = MockSwarm(count=n, base_port=base, local_port_base=base + n, mission=mission, time_scale=SCALE)
    recorder = Recorder()
    flight = Flight(mission, [Endpoint("udpin", "127.0.0.1", base + i) for i in range(n)],
                    options=FlightOptions(time_scale=SCALE), out_dir=tmp_path / "run", observer=recorder)
    return swarm, flight, recorder


async def test_silent_vehicle_is_excluded_told_to_hold_and_the_rest_finish_with_pause_and_commands(tmp_path) -> None:
    """Vehicle 3's downlink dies mid-crossing while it still hears us: it is excluded as stale and
    the hold it is sent stops it where it is, rather than it flying on at its last setpoint."""
    swarm, flight, rec = _setup(tmp_path)
    async with swarm:
        run = asyncio.create_task(flight.run())
        await until(lambda: flight.phase == "dgf" and flight.mission_t > 3.0, 90, "the DGF phase")
        assert flight.command("dance") is False and flight.rejected_commands == 1
        assert flight.command("pause") is True
        t_paused = flight.mission_t
        # Paused: zero-velocity setpoints; every vehicle comes to rest, game clock frozen.
        await until(lambda: max(np.hypot(*swarm.state(i).velocity[:2]) for i in range(N)) < 0.1, 60, "rest")
        assert flight.mission_t == pytest.approx(t_paused, abs=0.2)
        flight.command("resume")
        await until(lambda: flight.mission_t > 15.0, 60, "mission time 15 s")
        swarm.mute(3)
        await until(lambda: "stale" in rec.kinds(), 10, "the stale exclusion")
        await until(lambda: swarm.state(3).mode_name == "AUTO.LOITER", 10, "vehicle 3 in hold")
        await until(lambda: np.linalg.norm(swarm.state(3).velocity) < 0.2, 20, "vehicle 3 at rest")
        assert not run.done() and -swarm.state(3).position[2] > 5.0  # held in the air, mid-flight
        metrics = await asyncio.wait_for(run, 240)
    assert metrics["excluded"] == [{"uav": 3, "reason": "stale"}]
    assert metrics["passed"] == N - 1
    assert metrics["collisions"] == 0 and metrics["wall_crashes"] == 0 and metrics["max_hole_occupancy"] <= 1
    assert not metrics["success"]  # one vehicle never got through
    kinds = rec.kinds()
    assert {"command_rejected", "pause", "resume", "stale", "start", "assign"} <= set(kinds)
    stale = next(e for e in rec.events if e["kind"] == "stale")
    assert stale["uav"] == 3
    assert rec.states and {"id", "q", "p", "alt", "state", "hole", "passed"} <= set(rec.states[-1]["vehicles"][0])
    assert (tmp_path / "run" / "metrics.json").exists()


async def test_abort_leaves_every_vehicle_in_hold_and_at_rest(tmp_path) -> None:
    swarm, flight, rec = _setup(tmp_path)
    async with swarm:
        run = asyncio.create_task(flight.run())
        await until(lambda: flight.phase == "dgf" and flight.mission_t > 6.0, 90, "the DGF phase")
        assert max(np.hypot(*swarm.state(i).velocity[:2]) for i in range(N)) > 0.3  # really flying
        flight.abort("test")
        metrics = await asyncio.wait_for(run, 60)
        assert all(swarm.state(i).mode_name == "AUTO.LOITER" for i in range(N))
        assert all(swarm.state(i).armed for i in range(N))
        await until(lambda: max(np.linalg.norm(swarm.state(i).velocity) for i in range(N)) < 0.2, 30, "rest")
        alts = [-swarm.state(i).position[2] for i in range(N)]
    assert min(alts) > 5.0  # held in the air, not falling back to the ground
    assert metrics["aborted"] == "test" and not metrics["success"]
    assert "abort" in rec.kinds() and "hold" in rec.kinds()
