"""Real PX4 SIH: the paper's mission, N = 8, flown by one command (``fly --px4``)."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests.sitl.conftest import MISSIONS, assert_flight_succeeded, fly, metric_line, pids_under, read_metrics


@pytest.mark.sitl("px4")
@pytest.mark.timeout(420)
@pytest.mark.xfail(reason="known gap (issues 9/12): 5 of 6 runs since the passer fixes clean; one, with the host "
                   "overloaded (loop p99 136 ms), had 1 collision and 2 wall contacts on truth; the flight still "
                   "runs in CI and prints its figures", strict=False)
def test_px4_n8_two_holes_flown_by_fly_px4(tmp_path: Path, sitl_swarms) -> None:
    sitl_swarms.release()  # fly starts its own swarm on 14540+i
    rec = tmp_path / "rec"
    r = fly(str(MISSIONS / "two_holes.yaml"), "--px4", os.environ["DGF_PX4_SITL"], "--out", str(rec), "--quiet",
            timeout=400)
    m = read_metrics(rec)
    print(metric_line("px4 n8 two_holes", m))
    assert (rec / "sitl" / "007-px4" / "console.log").is_file()  # the instances' folders beside the record
    assert (rec / "truth.bin").stat().st_size > 0
    assert pids_under(rec) == []  # fly stopped the swarm it started
    assert_flight_succeeded(m, 8)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
