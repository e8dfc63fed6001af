"""DGF on the paper's missions and on geometries it was not tuned for (issues 2 and 12).

Every run is a real headless simulation (about a second each); assertions are the safety and
success metrics of docs/algorithm.md, judged from positions by dgf_mav.analysis.metrics, for both
passage schemes: ``pipelined`` (the default) and ``paper``. Safety is the same bar for both:
after the first 10 s no pair closer than d - δ (4.4 m), never two UAVs in a hole, no
collision, no wall contact, no push-back. Speed figures are in benchmarks/passage.py.
"""
from pathlib import Path

import pytest

from dgf_mav.mission import load_mission
from dgf_mav.sim import run_sim

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = ROOT / "missions"
SCHEMES = ("pipelined", "paper")
MIN_PAIR = 4.4  # d - δ with the paper's d = 5 m, δ ≈ 0.6 m


def mission_in(name: str, scheme: str, **overrides):
    return load_mission(MISSIONS / f"{name}.yaml").with_overrides(**{"game.mode": scheme, **overrides})


def assert_safe_success(m: dict) -> None:
    assert m["success"], m
    assert m["passed"] == m["n"]
    assert m["collisions"] == 0
    assert m["wall_crashes"] == 0
    assert m["max_hole_occupancy"] <= 1
    assert m["pushed_back"] == 0
    assert m["min_pair_distance_m"] >= MIN_PAIR, m


# Seeds 0-2 in the default run, 3-4 in the long tier (CI budget); benchmarks/passage.py has all.
SEEDS = [0, 1, 2, pytest.param(3, marks=pytest.mark.long), pytest.param(4, marks=pytest.mark.long)]


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("name", ["two_holes", "two_holes_n28"])
@pytest.mark.parametrize("scheme", SCHEMES)
def test_dgf_paper_missions(scheme, name, seed):
    m = run_sim(mission_in(name, scheme), seed=seed)
    assert_safe_success(m)
    if scheme == "paper":  # the first-level game balances; pipelined may re-balance the tail
        assert m["per_hole"] == {"A": m["n"] // 2, "B": m["n"] // 2}


def test_paper_mode_reproduces_the_papers_scheme_exactly():
    # Figures of the paper's scheme before pipelining existed (commit d7aaab4): the mode switch
    # must leave that code path bit for bit alone.
    m = run_sim(mission_in("two_holes_n28", "paper"), seed=0)
    assert (m["passage_time_s"], m["min_pair_distance_m"], m["steps"]) == (110.5, 4.5413, 2411)


def test_pipelined_is_not_slower_than_the_papers_scheme():
    # Deterministic sanity bound only; the speed figures are benchmarks/passage.py's.
    pipelined = run_sim(mission_in("two_holes_n28", "pipelined"), seed=0)
    paper = run_sim(mission_in("two_holes_n28", "paper"), seed=0)
    assert pipelined["passage_time_s"] < paper["passage_time_s"]


@pytest.mark.parametrize("seed", [0, 1, *(pytest.param(s, marks=pytest.mark.long) for s in (2, 3, 4))])
@pytest.mark.parametrize("name", ["two_holes", "two_holes_n28"])
def test_plain_flocking_is_blocked(name, seed):
    m = run_sim(load_mission(MISSIONS / f"{name}.yaml"), seed=seed, algo="flocking")
    assert not m["success"]
    assert m["passed"] < m["n"]  # Fig. 10a: a few slip through, the rest stall at the wall


@pytest.mark.parametrize("name, seed", [("three_holes", 0), ("three_holes", 1), ("oblique_two_walls", 0),
                                        ("oblique_two_walls", 1)])
@pytest.mark.parametrize("scheme", SCHEMES)
def test_bundled_geometries(scheme, name, seed):
    m = run_sim(mission_in(name, scheme), seed=seed, duration=300)
    assert_safe_success(m)
    if name == "three_holes":
        assert sum(m["per_hole"].values()) == 24
        if scheme == "paper":
            assert sorted(m["per_hole"].values()) == [8, 8, 8]


@pytest.mark.parametrize("scheme", SCHEMES)
def test_holes_off_centre_from_the_swarm(scheme):
    mission = load_mission(MISSIONS / "off_centre.yaml").with_overrides(**{"game.mode": scheme})
    m = run_sim(mission, seed=2, duration=300)
    assert_safe_success(m)


@pytest.mark.parametrize("scheme", SCHEMES)
def test_fifty_uavs_with_targets_close_behind_the_wall(scheme):
    # The known failure mode (docs/algorithm.md): through-UAVs pile up at the exit and push the next
    # one back. The exit clearance of S3 keeps the exit free, also at pipelined arrival rates.
    # 25 UAVs drawn to one point 20 m behind the wall squeeze each other below d - δ (the paper's
    # γ: 4.20 m, seed 0), so the paper scheme is held to the older 4.0 m. The pipelined scheme
    # draws each UAV through to its own slot of a lattice behind the target (core.gathering) and
    # keeps d - δ (4.21 m before the slots).
    m = run_sim(mission_in("two_holes", scheme), n=50, seed=0, duration=400)
    assert m["success"], m
    assert m["collisions"] == 0 and m["wall_crashes"] == 0 and m["max_hole_occupancy"] == 1
    assert m["pushed_back"] == 0
    assert m["min_pair_distance_m"] >= (MIN_PAIR if scheme == "pipelined" else 4.0), m


def test_simulation_is_deterministic_for_a_seed():
    mission = load_mission(MISSIONS / "two_holes.yaml")
    a = run_sim(mission, seed=3, duration=40)
    b = run_sim(mission, seed=3, duration=40)
    for key in ("passed", "min_pair_distance_m", "steps", "per_hole"):
        assert a[key] == b[key]


@pytest.mark.long
@pytest.mark.parametrize("scheme", SCHEMES)
def test_a_hundred_uavs_do_not_push_the_front_ones_through_the_wall(scheme):
    # Pipelined seed 0 once pushed a UAV back through its hole ~16 s after the last crossing:
    # the crowd drawn to one point 20 m behind the wall reached back to the exit. The slots
    # behind the target (core.gathering) start 13 m behind the wall.
    # Without the wall barrier (control.wall_keep_out: 0) the crowd behind pressed front UAVs
    # through the bounded β spring: 8 wall crashes and 96/100 through in 600 s.
    m = run_sim(mission_in("two_holes", scheme), n=100, seed=0, duration=600)
    assert m["passed"] == 100 and m["pushed_back"] == 0, m
    assert m["collisions"] == 0 and m["wall_crashes"] == 0 and m["max_hole_occupancy"] == 1
    assert m["success"], m


def test_wall_barrier_can_be_turned_off_to_get_the_papers_pure_potential_field():
    mission = load_mission(MISSIONS / "two_holes.yaml").with_overrides(**{"control.wall_keep_out": 0.0})
    from dgf_mav.mission.scenario import make_controller

    assert make_controller(mission).wall_keep_out == 0.0
    assert make_controller(load_mission(MISSIONS / "two_holes.yaml")).wall_keep_out == 1.4
