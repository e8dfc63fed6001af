"""Fault scenarios flown end to end: an in-process Flight against an in-process MockSwarm.

Both sides talk real MAVLink bytes over real UDP on 127.0.0.1; sharing a process only lets a
scenario reach into the mock (reboot a vehicle, read its true mode and speed). The same
functions drive the tests (``test_link_faults.py``) and ``benchmarks/fault_matrix.py``, which
prints the outcome table.
"""
from __future__ import annotations

import asyncio
import json
import sys
import time
from collections import Counter
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dgf_mav.errors import LinkError
from dgf_mav.link.ports import free_udp_block
from dgf_mav.flight.flight import Flight, FlightOptions
from dgf_mav.link.urls import Endpoint
from dgf_mav.mission import load_mission
from mock_autopilot.swarm import MockSwarm

ROOT = Path(__file__).resolve().parents[2]
MISSION = ROOT / "missions" / "two_holes.yaml"
# The flight and the mock share this process, so one core. N=8 at 4x needs that whole core
# (measured) and a busy host left it behind its own clock; N=4 at 3x needs about 0.4 of it.
# Four vehicles through two holes still queue, pass one at a time and face each fault.
SCALE = 3.0  # mission seconds per wall second
N = 4

During = Callable[[MockSwarm, Flight], Awaitable[None]]


class Recorder:
    def __init__(self) -> None:
        self.events: list[dict] = []

    def on_state(self, snapshot: dict) -> None:
        pass

    def on_event(self, event: dict) -> None:
        self.events.append(event)

    def kinds(self) -> Counter[str]:
        return Counter(e["kind"] for e in self.events)


@dataclass
class Outcome:
    name: str
    metrics: dict[str, Any]
    events: list[dict]
    error: str | None
    safe_stop: bool  # every vehicle out of (armed) OFFBOARD and at rest after the flight
    record_kinds: Counter[str] = field(default_factory=Counter)  # from events.jsonl on disk
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return bool(self.metrics.get("success"))


async def until(condition: Callable[[], bool], timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        await asyncio.sleep(0.02)


def mission_time_reached(flight: Flight, t: float) -> Callable[[], bool]:
    return lambda: flight.phase == "dgf" and flight.mission_t > t


async def at_rest_and_out_of_offboard(swarm: MockSwarm, timeout: float = 60.0) -> bool:
    """Safe stop as the vehicle sees it: nobody armed in OFFBOARD, nobody moving."""
    def ok() -> bool:
        for i in range(swarm.count):
            s = swarm.state(i)
            if not s.alive:
                continue
            if s.armed and s.mode_name == "OFFBOARD":
                return False
            if np.linalg.norm(s.velocity) > 0.2:
                return False
        return True
    try:
        await swarm.wait_for(ok, timeout=timeout, what="all out of OFFBOARD and at rest")
        return True
    except TimeoutError:
        return False


async def run_scenario(name: str, out_dir: Path, *, n: int = N, swarm_kwargs: dict | None = None,
                       options: dict | None = None, during: During | None = None,
                       mission_overrides: dict | None = None,
                       intruder: Callable[[int, int], MockSwarm] | None = None,
                       flight_timeout: float = 240.0, scale: float = SCALE) -> Outcome:
    """Fly one scenario; a LinkError from the flight is an outcome (``error``), not a crash.

    ``intruder`` starts a second mock on one vehicle's URL once that vehicle is discovered.
    """
    mission = load_mission(MISSION)
    if mission_overrides:
        mission = mission.with_overrides(**mission_overrides)
    base = free_udp_block(2 * (n + 2))
    # Link faults are judged on a vehicle whose response the predictor knows exactly (the ideal
    # 0.2 s loop and the first-order predictor), so what a scenario shows is the fault's effect;
    # flight quality on the identified PX4/ArduCopter responses is flown elsewhere (the
    # embedded-default e2e test, the SITL tier, benchmarks/sitl_flights.py).
    swarm_kwargs = {"responses": "ideal", **(swarm_kwargs or {})}
    options = {"predictor": "lag", **(options or {})}
    swarm = MockSwarm(count=n, base_port=base, local_port_base=base + n, mission=mission, time_scale=scale,
                      **(swarm_kwargs or {}))
    rec = Recorder()
    opts = FlightOptions(time_scale=scale, **(options or {}))
    flight = Flight(mission, [Endpoint("udpin", "127.0.0.1", base + i) for i in range(n)], options=opts,
                    out_dir=out_dir, observer=rec)
    error: str | None = None
    extra: dict[str, Any] = {}
    other = intruder(base, n) if intruder else None
    async with swarm:
        run = asyncio.create_task(flight.run())
        side = asyncio.create_task(during(swarm, flight)) if during else None
        if other is not None:
            await until(lambda: run.done() or flight.sessions and flight.sessions[0].target is not None, 60,
                        "discovery")
            await other.start()
        try:
            metrics = await asyncio.wait_for(run, flight_timeout)
        except LinkError as err:
            error = str(err)
            metrics = flight.result or {}
        finally:
            if side is not None:
                if not side.done() and not flight.game_started:
                    side.cancel()  # waiting for a flight moment that will not come
                try:
                    extra = await asyncio.wait_for(side, 90) or {}
                except (asyncio.CancelledError, asyncio.TimeoutError, AssertionError):
                    pass
            if other is not None:
                extra["intruder_rx"], extra["intruder_tx"] = other.rx[0], other.tx[0]
                await other.stop()
        safe = await at_rest_and_out_of_offboard(swarm)
        extra["mock_stats"] = [swarm.stats(i) for i in range(n)]
    kinds: Counter[str] = Counter()
    events_path = out_dir / "events.jsonl"
    if events_path.exists():
        kinds = Counter(json.loads(line)["kind"] for line in events_path.read_text().splitlines() if line.strip())
    return Outcome(name, metrics, rec.events, error, safe, kinds, extra)


# ---- the scenarios --------------------------------------------------------------------------
def link_faults(loss: float, delay_ms_mission: float, jitter_ms_mission: float, duplicate: float,
                scale: float = SCALE) -> dict:
    """Mock fault injector settings; delays are wall ms on the wire (mission ms / time scale)."""
    return dict(loss=loss, delay_ms=delay_ms_mission / scale, jitter_ms=jitter_ms_mission / scale,
                duplicate=duplicate, seed=7)


def reboot_vehicle(index: int, at_t: float) -> During:
    async def during(swarm: MockSwarm, flight: Flight) -> dict:
        await until(mission_time_reached(flight, at_t), 120, f"mission time {at_t}")
        swarm.reboot(index)
        return {"rebooted": index}
    return during


def intruder_on_url(index: int, sysid: int) -> Callable[[int, int], MockSwarm]:
    """Another autopilot (its own sysid) streaming to vehicle ``index``'s controller port."""
    def make(base: int, n: int) -> MockSwarm:
        return MockSwarm(count=1, base_port=base + index, local_port_base=base + 2 * n, time_scale=SCALE,
                         sysids=[sysid], spawn=[[0.0, 30.0]])
    return make


def row(o: Outcome) -> dict[str, Any]:
    m = o.metrics
    notable = {"vehicle_reboot", "failsafe", "stale", "sysid_collision", "foreign_vehicle", "telemetry_rejected",
               "separation_hold", "geofence_breach", "geofence_clamp", "altitude_limit", "vehicle_back", "wall_contact",
               "wall_crash"}
    said = sorted(k for k in o.record_kinds if k in notable)
    link = m.get("link", {})
    return {
        "scenario": o.name,
        "success": m.get("success"),
        "safe_stop": o.safe_stop,
        "collisions": m.get("collisions"),
        "wall": m.get("wall_crashes"),
        "min_pair_m": m.get("min_pair_distance_m"),
        "passage_s": m.get("passage_time_s"),
        "passed": m.get("passed"),
        "excluded": [f"{e['uav']}:{e['reason']}" for e in m.get("excluded", [])],
        "error": o.error,
        "record": said,
        "rejected": link.get("rejected", {}),
        "retries": link.get("command_retries"),
    }


def hostile_sender(count: int = 30000, rate: float = 2500.0, at_t: float = 2.0) -> During:
    """From mission time ``at_t``, a separate process blasts ``count`` hostile datagrams at
    every controller port (see hostile.py); returns what it sent."""
    async def during(swarm: MockSwarm, flight: Flight) -> dict:
        await until(mission_time_reached(flight, at_t), 120, f"mission time {at_t}")
        ports = ",".join(str(s.endpoint.port) for s in flight.sessions)
        sysids = ",".join(str(s.target[0]) for s in flight.sessions)
        proc = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "tests.hardening.hostile", "--ports", ports, "--sysids", sysids,
            "--count", str(count), "--rate", str(rate), cwd=str(ROOT), stdout=asyncio.subprocess.PIPE)
        out, _ = await proc.communicate()
        return {"hostile": json.loads(out.decode().strip().splitlines()[-1])}
    return during
