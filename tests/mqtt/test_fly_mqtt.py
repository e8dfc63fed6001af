"""End to end: ``dgf-mav fly --mqtt`` against the embedded mock swarm and a real broker.

The flight runs as its own process, exactly as an operator starts it; the test is the
operator's dashboard: it subscribes, sends commands, and pulls the broker's plug.
"""
from __future__ import annotations

import asyncio
import contextlib
import json
import os
import signal
import sys
from collections.abc import AsyncIterator
from pathlib import Path

import pytest

from tests.mqtt.conftest import Broker
from tests.mqtt.helpers import Subscriber, publish, until

ROOT = Path(__file__).resolve().parents[2]
MISSION = ROOT / "missions" / "two_holes.yaml"
SCALE = "4"
TOPICS = ["dgf/two_holes/state", "dgf/two_holes/events"]
pytestmark = pytest.mark.slow


@contextlib.asynccontextmanager
async def flying(broker: Broker, out: Path) -> AsyncIterator[asyncio.subprocess.Process]:
    """``fly`` as its own process, stopped (Ctrl-C, then SIGKILL) if a test fails while it flies:
    a flight left running by a failed assertion flew on beside the next test and starved it
    (half its loop periods overrun)."""
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "dgf_mav.cli", "fly", str(MISSION), "--time-scale", SCALE, "--mqtt", broker.url,
        "--out", str(out), "--quiet", cwd=ROOT, env=dict(os.environ, PYTHONUNBUFFERED="1"),
        stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE)
    try:
        yield proc
    finally:
        if proc.returncode is None:
            proc.send_signal(signal.SIGINT)
            try:
                await asyncio.wait_for(proc.communicate(), 20)
            except asyncio.TimeoutError:
                proc.kill()
                await proc.communicate()


async def finish(proc: asyncio.subprocess.Process, timeout: float = 180.0) -> tuple[int, str]:
    try:
        out, err = await asyncio.wait_for(proc.communicate(), timeout)
    except asyncio.TimeoutError:
        proc.kill()
        out, err = await proc.communicate()
        raise AssertionError(f"fly did not finish: {err.decode()[-2000:]}") from None
    return proc.returncode or 0, (out + err).decode()


def states(sub: Subscriber) -> list[dict]:
    return sub.messages["dgf/two_holes/state"]


def events(sub: Subscriber, kind: str) -> list[dict]:
    return [e for e in sub.messages["dgf/two_holes/events"] if e.get("kind") == kind]


def in_dgf(sub: Subscriber) -> bool:
    return any(s.get("phase") == "dgf" for s in states(sub))


async def test_fly_streams_state_and_events_and_obeys_pause_and_resume(broker: Broker, tmp_path: Path) -> None:
    async with Subscriber(broker.port, TOPICS) as sub:
        async with flying(broker, tmp_path / "rec") as proc:
            await until(lambda: in_dgf(sub) or proc.returncode is not None, 120, "the DGF phase")
            await publish(broker.port, "dgf/two_holes/cmd", [b"pause"])
            await until(lambda: bool(events(sub, "pause")), 30, "pause event")
            # Holding: once paused, snapshots show every vehicle at (near) rest and the clock stopped.
            # Sample the drift only once the swarm has settled into the hold (vehicles that were
            # moving at the pause brake over ~1 s; measuring during that made the check flaky).
            await until(lambda: any(s["paused"] and all(abs(v["p"][0]) + abs(v["p"][1]) < 0.1 for v in s["vehicles"])
                                    for s in states(sub)), 30, "the swarm at rest while paused")
            still = [s for s in states(sub) if s["paused"]]
            await until(lambda: len([s for s in states(sub) if s["paused"]]) >= len(still) + 5, 30, "more paused states")
            paused = [k for k, s in enumerate(states(sub)) if s["paused"]][-5:]
            held = [states(sub)[k] for k in paused]
            assert len({s["t"] for s in held}) == 1  # mission time does not advance while paused
            first, last = held[0]["vehicles"], held[-1]["vehicles"]
            drift = max(abs(a["q"][0] - b["q"][0]) + abs(a["q"][1] - b["q"][1]) for a, b in zip(first, last))
            arrived = sub.arrived["dgf/two_holes/state"]
            span = (arrived[paused[-1]] - arrived[paused[0]]) * float(SCALE)  # mission seconds
            # The SITL tier's hold bar, 1 m over 5 s (|dN| + |dE|): the PX4 personality stops with
            # PX4's slow tail, still creeping below the 0.1 m/s "at rest" above for seconds. Five
            # snapshots span several mission seconds at 4x, so the drift is taken per 5 s of them
            # (1.001 m over an unmeasured span once in CI). Still flying at cruise would be metres.
            assert drift * 5.0 / max(span, 5.0) < 1.0, (drift, span)
            await publish(broker.port, "dgf/two_holes/cmd", [b'{"cmd": "resume"}'])
            code, output = await finish(proc)
            await until(lambda: bool(events(sub, "end")), 15, "end event")
    assert code == 0, output[-2000:]
    assert events(sub, "resume")
    end = events(sub, "end")[-1]
    assert end["metrics"]["success"] is True and end["metrics"]["passed"] == 8
    kinds = {e["kind"] for e in sub.messages["dgf/two_holes/events"]}
    assert {"start", "assign", "grant", "cross", "pause", "resume", "end"} <= kinds
    seqs = [s["seq"] for s in states(sub)]
    assert seqs == sorted(seqs) and len(seqs) > 20
    assert {v["id"] for v in states(sub)[-1]["vehicles"]} == set(range(8))


async def test_abort_over_mqtt_ends_the_flight_safely_within_5_s(broker: Broker, tmp_path: Path) -> None:
    async with Subscriber(broker.port, TOPICS) as sub:
        async with flying(broker, tmp_path / "rec") as proc:
            await until(lambda: in_dgf(sub) or proc.returncode is not None, 120, "the DGF phase")
            await publish(broker.port, "dgf/two_holes/cmd", [b"abort"])
            code, output = await finish(proc, 60)
            await until(lambda: bool(events(sub, "end")), 15, "end event")
    abort, hold, end = events(sub, "abort")[0], events(sub, "hold")[-1], events(sub, "end")[-1]
    assert hold["vehicles"] == 8  # every vehicle out of OFFBOARD into Hold: the safe stop
    assert hold["flight_t"] - abort["flight_t"] <= 5.0  # on the flight's own clock, not the test's
    assert end["metrics"]["aborted"] == "operator"
    assert code == 1, output[-2000:]  # ran, did not succeed
    metrics = json.loads((tmp_path / "rec" / "metrics.json").read_text())
    assert metrics["aborted"] == "operator"


async def test_killing_the_broker_mid_flight_leaves_the_flight_unharmed(broker: Broker, tmp_path: Path) -> None:
    async with flying(broker, tmp_path / "rec") as proc:
        async with Subscriber(broker.port, TOPICS) as sub:
            await until(lambda: in_dgf(sub) or proc.returncode is not None, 120, "the DGF phase")
            broker.kill()
        code, output = await finish(proc)
    assert code == 0, output[-2000:]
    assert "Traceback" not in output
    metrics = json.loads((tmp_path / "rec" / "metrics.json").read_text())
    assert metrics["success"] is True and metrics["passed"] == 8
