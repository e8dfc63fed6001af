"""DGF on the paper's missions and on geometries it was not tuned for (issue 2 acceptance).

Every run is a real headless simulation (about a second each); assertions are the safety and
success metrics of ALGORITHM.md, judged from positions by dgf_mav.analysis.metrics.
"""
from pathlib import Path

import pytest

from dgf_mav.mission import load_mission, parse_mission
from dgf_mav.sim import run_sim

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = ROOT / "missions"


def assert_safe_success(m: dict) -> None:
    assert m["success"], m
    assert m["passed"] == m["n"]
    assert m["collisions"] == 0
    assert m["wall_crashes"] == 0
    assert m["max_hole_occupancy"] <= 1
    assert m["min_pair_distance_m"] >= 4.0


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("name", ["two_holes", "two_holes_n28"])
def test_dgf_paper_missions(name, seed):
    m = run_sim(load_mission(MISSIONS / f"{name}.yaml"), seed=seed)
    assert_safe_success(m)
    assert m["per_hole"] == {"A": m["n"] // 2, "B": m["n"] // 2}  # the first-level game balances


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("name", ["two_holes", "two_holes_n28"])
def test_plain_flocking_is_blocked(name, seed):
    m = run_sim(load_mission(MISSIONS / f"{name}.yaml"), seed=seed, algo="flocking")
    assert not m["success"]
    assert m["passed"] < m["n"]  # Fig. 10a: a few slip through, the rest stall at the wall


@pytest.mark.parametrize("name, seed", [("three_holes", 0), ("three_holes", 1), ("oblique_two_walls", 0),
                                        ("oblique_two_walls", 1)])
def test_bundled_geometries(name, seed):
    mission = load_mission(MISSIONS / f"{name}.yaml")
    m = run_sim(mission, seed=seed, duration=300)
    assert_safe_success(m)
    if name == "three_holes":
        assert sorted(m["per_hole"].values()) == [8, 8, 8]


def off_centre_mission() -> dict:
    # Both holes well to one side of the swarm, different widths, wall farther out.
    return {
        "name": "off_centre",
        "swarm": {"count": 16},
        "walls": [{"start": [70, -150], "end": [70, 150],
                   "holes": [{"name": "L", "center": [70, 38], "width": 3.8},
                             {"name": "R", "center": [70, 64], "width": 4.4}]}],
        "targets": {"L": [100, 38], "R": [100, 64]},
    }


def test_holes_off_centre_from_the_swarm():
    m = run_sim(parse_mission(off_centre_mission()), seed=2, duration=300)
    assert_safe_success(m)


def test_fifty_uavs_with_targets_close_behind_the_wall():
    # The known failure mode (ALGORITHM.md): through-UAVs pile up at the exit and push the next
    # one back. The exit clearance of S3 keeps the exit free.
    mission = load_mission(MISSIONS / "two_holes.yaml")
    m = run_sim(mission, n=50, seed=0, duration=400)
    assert_safe_success(m)
    assert m["pushed_back"] == 0


def test_simulation_is_deterministic_for_a_seed():
    mission = load_mission(MISSIONS / "two_holes.yaml")
    a = run_sim(mission, seed=3, duration=40)
    b = run_sim(mission, seed=3, duration=40)
    for key in ("passed", "min_pair_distance_m", "steps", "per_hole"):
        assert a[key] == b[key]


def test_a_hundred_uavs_do_not_push_the_front_ones_through_the_wall():
    # Without the wall barrier (control.wall_keep_out: 0) the crowd behind pressed front UAVs
    # through the bounded β spring: 8 wall crashes and 96/100 through in 600 s.
    mission = load_mission(MISSIONS / "two_holes.yaml")
    m = run_sim(mission, n=100, seed=0, duration=600)
    assert m["success"], m
    assert m["collisions"] == 0 and m["wall_crashes"] == 0 and m["max_hole_occupancy"] == 1


def test_wall_barrier_can_be_turned_off_to_get_the_papers_pure_potential_field():
    mission = load_mission(MISSIONS / "two_holes.yaml").with_overrides(**{"control.wall_keep_out": 0.0})
    from dgf_mav.mission.scenario import make_controller

    assert make_controller(mission).wall_keep_out == 0.0
    assert make_controller(load_mission(MISSIONS / "two_holes.yaml")).wall_keep_out == 1.4
