"""Real PX4 SIH: the paper's mission flown by one command (``fly --px4``), N = 4 and N = 8.

N=8 runs in CI: with the separation barrier and passers never pushed sideways, 5 of 5 runs on
this host were clean (truth minimum pair 4.14-4.49 m). N=4 is in the long tier (CI budget: N=8
covers what it does)."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests.sitl.conftest import MISSIONS, assert_flight_succeeded, fly, metric_line, pids_under, read_metrics


def _fly_px4(tmp_path: Path, sitl_swarms, n: int) -> tuple[dict, str, int]:
    """Fly N real PX4 through ``fly --px4``; (metrics, fly's output, exit code) once the record checks hold."""
    sitl_swarms.release()  # fly starts its own swarm on 14540+i
    rec = tmp_path / "rec"
    r = fly(str(MISSIONS / "two_holes.yaml"), "--px4", os.environ["DGF_PX4_SITL"], "--n", str(n), "--out", str(rec),
            "--quiet", timeout=400)
    m = read_metrics(rec)
    print(metric_line(f"px4 n{n} two_holes", m))
    assert (rec / "sitl" / f"{n - 1:03d}-px4" / "console.log").is_file()  # the instances' folders beside the record
    assert (rec / "truth.bin").stat().st_size > 0
    assert pids_under(rec) == []  # fly stopped the swarm it started
    return m, r.stdout[-2000:] + r.stderr[-2000:], r.returncode


@pytest.mark.long
@pytest.mark.sitl("px4")
@pytest.mark.timeout(420)
def test_px4_n4_two_holes_flown_by_fly_px4(tmp_path: Path, sitl_swarms) -> None:
    m, output, code = _fly_px4(tmp_path, sitl_swarms, 4)
    assert_flight_succeeded(m, 4)
    assert code == 0, output


@pytest.mark.sitl("px4")
@pytest.mark.timeout(420)
def test_px4_n8_two_holes_flown_by_fly_px4(tmp_path: Path, sitl_swarms) -> None:
    m, output, code = _fly_px4(tmp_path, sitl_swarms, 8)
    assert_flight_succeeded(m, 8)
    assert code == 0, output
