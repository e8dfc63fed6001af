"""SIGSTOP/SIGCONT of a ``dgf-mav fly`` process (the embedded mock runs on in its own process
group): after the pause the flight records the stall, sends no setpoint again, holds the
vehicles and exits 1 with ``aborted: stall`` in metrics.json."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from .harness import MISSION, ROOT, metrics, read_events

pytestmark = [pytest.mark.slow, pytest.mark.timeout(240)]


def _wait_for(cond, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.1)


def _has_event(out: Path, kind: str) -> bool:
    path = out / "events.jsonl"
    if not path.exists():
        return False
    return any(json.loads(line).get("kind") == kind for line in path.read_text().splitlines() if line.strip())


def test_sigstop_sigcont_of_fly_is_a_stall_then_a_safe_stop(tmp_path) -> None:
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "dgf_mav.cli", "fly", str(MISSION), "--n", "3", "--time-scale", "1",
                             "--out", str(out), "--quiet"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=dict(os.environ, PYTHONUNBUFFERED="1"))
    try:
        _wait_for(lambda: _has_event(out, "start") or proc.poll() is not None, 150, "the DGF phase")
        assert proc.poll() is None, proc.communicate()
        time.sleep(2.0)
        proc.send_signal(signal.SIGSTOP)
        time.sleep(3.0)  # far past the stall limit and the mock's offboard-loss failsafe
        proc.send_signal(signal.SIGCONT)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 1, (stdout, stderr)
    m = metrics(out)
    events = read_events(out)
    kinds = [e["kind"] for e in events]
    assert m["aborted"] == "stall" and m["loop"]["stalls"] == 1 and m["success"] is False, (
        m["aborted"], m["loop"], m["excluded"],
        [e for e in events if e["kind"] not in ("vehicle_waiting", "origin")][-40:])
    assert "stall" in kinds and "hold" in kinds[kinds.index("stall"):]
    stall = events[kinds.index("stall")]
    assert stall["gap_s"] > 2.0  # what was measured is the pause, not a cycle's run time
