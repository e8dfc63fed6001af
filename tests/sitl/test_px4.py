"""Real PX4 SIH: the paper's mission flown by one command (``fly --px4``), N = 4 and N = 8.

N = 8 runs in CI; N = 4 is in the long tier. N = 8 left CI once before, after a clean-clone
run had one wall contact by truth (a 70 s flight; estimates clear). That flight was from
before PX4's profile took its feed-forward gain from fly's own loop (0.774, not the open-loop
1.14; docs/response-model.md): on the old gain vehicles delivered a median 10 % of any
sustained acceleration asked, so passers crawled and braked late. Since, every real run had
0 collisions and 0 wall contacts by truth (README runs 17-24 and two more at 0.75: 41.6-45.8 s,
truth minimum pair 3.94-4.60 m). Since the passers' axis pull went to 2 rad/s
(docs/algorithm.md) no run had a wall contact but one with a second flight running beside it on
the two cores (loop p99 66 ms: one vehicle left OFFBOARD, one collision), which is why the suite
never runs two flights at once (tests/conftest.py). At 1 rad/s one run in six had a passer touch
a hole's edge on truth while its estimate had it clear (PX4 SIH's position estimate is 0.2 m std
per axis off its truth; a 2 m vehicle in a 3.6 m hole has 0.8 m).
"""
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
