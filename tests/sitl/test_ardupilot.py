"""Real ArduCopter SITL, faster than real time: ``fly --ardupilot --time-scale 2`` runs the
instances with ``--speedup 2``, so the 30-45 s cold start and the flight take half.

Why not 4x: every limit in mission seconds shrinks by the scale in wall seconds, so at 4x a
vehicle is stale after 0.25 s of silence. On a loaded CI host two of four instances went that
quiet together (loop p99 53 ms against 7 ms here) and were excluded; 2x leaves 0.5 s."""
from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import pytest

from tests.sitl.conftest import (
    MISSIONS,
    assert_flight_succeeded,
    fly,
    metric_line,
    pids_under,
    read_metrics,
    start_fly,
    wait_for_event,
)

SPEEDUP = 2


@pytest.mark.sitl("ardupilot")
@pytest.mark.timeout(420)
def test_ardupilot_n4_two_holes_sped_up(tmp_path: Path, sitl_swarms) -> None:
    sitl_swarms.release()
    rec = tmp_path / "rec"
    r = fly(str(MISSIONS / "two_holes.yaml"), "--ardupilot", os.environ["DGF_ARDUPILOT_SITL"], "--n", "4",
            "--time-scale", str(SPEEDUP), "--ready-timeout", "120", "--out", str(rec), "--quiet", timeout=400)
    m = read_metrics(rec)
    print(metric_line(f"ardupilot n4 two_holes x{SPEEDUP}", m))
    assert pids_under(rec) == []
    assert_flight_succeeded(m, 4)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]


@pytest.mark.sitl("ardupilot")
@pytest.mark.long
@pytest.mark.timeout(420)
def test_a_frozen_arducopter_is_excluded_told_to_hold_and_hits_nothing(tmp_path: Path, sitl_swarms) -> None:
    """One real ArduCopter goes silent mid-crossing (its process stopped for 1.5 s, 3 s of its
    time): the flight excludes it as stale and tells it to hold; on continuing it brakes where
    it is (BRAKE) instead of flying on at its last setpoint, and the others finish around it."""
    sitl_swarms.release()
    rec = tmp_path / "rec"
    proc = start_fly(str(MISSIONS / "two_holes.yaml"), "--ardupilot", os.environ["DGF_ARDUPILOT_SITL"], "--n", "4",
                     "--time-scale", str(SPEEDUP), "--ready-timeout", "120", "--out", str(rec), "--quiet")
    try:
        wait_for_event(rec, "start", 200, proc)
        time.sleep(5.0)  # mid-crossing at 2x
        victim = 0
        pids = pids_under(rec / "sitl" / f"{victim:03d}-ardupilot")
        assert pids, "no ArduCopter process in its instance folder"
        for pid in pids:
            os.kill(pid, signal.SIGSTOP)
        time.sleep(1.5)
        for pid in pids:
            os.kill(pid, signal.SIGCONT)
        out, _ = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    m = read_metrics(rec)
    print(metric_line("ardupilot n4 one frozen", m))
    events = [json.loads(line) for line in (rec / "events.jsonl").read_text().splitlines() if line.strip()]
    assert m["excluded"] == [{"uav": victim, "reason": "stale"}], out[-2000:]
    assert any(e["kind"] == "vehicle_mode" and e.get("uav") == victim and e.get("mode") == "hold" for e in events)
    truth = m["truth"]
    assert truth["collisions"] == 0 and truth["wall_crashes"] == 0
    assert truth["passed"] >= 2 and m["max_hole_occupancy"] <= 1
    assert pids_under(rec) == []
