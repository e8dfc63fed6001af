"""Real ArduCopter SITL, faster than real time: ``fly --ardupilot --time-scale 4`` runs the
instances with ``--speedup 4``, so the 30-45 s cold start and the flight take a quarter."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests.sitl.conftest import MISSIONS, assert_flight_succeeded, fly, metric_line, pids_under, read_metrics

SPEEDUP = 4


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
