"""``dgf-mav sim --vehicle``: the core flown through the flight's predictor and guidance on the
mock's physics with a real autopilot's identified response, a modelled link, no sockets.

Deterministic (seeded loss, fixed steps), so these are exact regressions of behaviour that
the real-time flights show only statistically."""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dgf_mav.analysis.metrics import MetricsAccumulator
from dgf_mav.mission import load_mission
from dgf_mav.mission.scenario import make_controller
from dgf_mav.sim import run_sim
from dgf_mav.sim.vehicles import LinkModel, ResponseSwarm

ROOT = Path(__file__).resolve().parents[1]
TWO_HOLES = load_mission(ROOT / "missions" / "two_holes.yaml")


def lone_uav_clearance(start: tuple[float, float]) -> tuple[int, float]:
    """One UAV from ``start`` to the nearer hole on PX4's response: (passed, wall clearance m)."""
    mission = TWO_HOLES.with_overrides(**{"swarm.count": 1})
    swarm = ResponseSwarm(mission, make_controller(mission, n=1), np.array([start], dtype=float), vehicle="px4_sih")
    metrics = MetricsAccumulator(mission, 1)
    for k in range(1600):
        t = k * mission.control.dt
        swarm.control(t)
        metrics.update(t, swarm.q)
        swarm.advance()
        if np.isfinite(metrics.through_time[0]) and t > metrics.through_time[0] + 3.0:
            break
    result = metrics.result()
    return result["passed"], result["min_wall_clearance_m"]


@pytest.mark.parametrize("start", [(0.0, 60.0), (10.0, 45.0), (0.0, -10.0)])
def test_a_uav_arriving_diagonally_on_px4s_response_passes_through_the_middle_of_the_hole(start):
    # A 2 m wide UAV in a 3.6 m hole has at most 0.8 m to either edge. The plain σ1 pull onto
    # the axis left 0.50-0.62 m from these starts (it overshoots the axis on PX4's slow
    # response; in swarms that became wall contacts); the passer's damped pull keeps 0.78-0.80.
    passed, clearance = lone_uav_clearance(start)
    assert passed == 1
    assert clearance >= 0.7


def test_the_paper_mission_on_px4s_response_and_a_30ms_link_succeeds_with_margin():
    m = run_sim(TWO_HOLES, vehicle="px4_sih", link=LinkModel(age=0.03, uplink=0.01))
    assert m["success"], m
    assert m["min_pair_distance_m"] >= 4.2
    assert m["min_wall_clearance_m"] >= 0.5
    assert m["vehicle"]["response"] == "px4_sih" and m["vehicle"]["telemetry_age_s"] == 0.03


def test_prediction_is_what_keeps_28_uavs_apart_on_px4s_response():
    mission = TWO_HOLES.with_overrides(**{"swarm.count": 28})
    link = LinkModel(age=0.03, uplink=0.01)
    predicted = run_sim(mission, vehicle="px4_sih", link=link, predictor="model")
    assert predicted["success"] and predicted["min_pair_distance_m"] >= 4.4, predicted  # measured 4.53 m, 66.3 s
    # Blind, only the separation barrier keeps the pairs apart, by braking them: 75.9 s measured.
    blind = run_sim(mission, vehicle="px4_sih", link=link, predictor="none")
    assert blind["passage_time_s"] > 1.1 * predicted["passage_time_s"], (blind, predicted)
    # Blind and without the barrier the lag alone takes most of the margin (3.60 m measured;
    # 2.56 m on the profile's former feed-forward gain of 1.14, which made PX4 look quicker).
    bare = run_sim(mission.with_overrides(**{"control.separation_floor": 0.0}), vehicle="px4_sih", link=link,
                   predictor="none")
    assert bare["min_pair_distance_m"] < 4.0, bare


def test_loss_is_applied_and_counted_each_way():
    m = run_sim(TWO_HOLES, vehicle="ardupilot_copter", link=LinkModel(loss=0.2), duration=20.0)
    v = m["vehicle"]
    cycles = 20.0 / TWO_HOLES.control.dt * TWO_HOLES.swarm.count
    assert 0.15 < v["telemetry_lost"] / cycles < 0.25
    assert 0.15 < v["setpoints_lost"] / cycles < 0.25


@pytest.mark.parametrize("args, needle", [
    (["--vehicle", "no_such_profile"], "--vehicle: response profile 'no_such_profile'"),
    (["--vehicle", "px4_sih", "--telemetry-age", "5000"], "--telemetry-age: must be within 0-1000 ms"),
    (["--vehicle", "px4_sih", "--loss", "1"], "--loss: must be in [0, 1)"),
])
def test_bad_vehicle_options_are_one_line_and_exit_2(args, needle, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "dgf_mav.cli", "sim", str(ROOT / "missions" / "two_holes.yaml"),
                           "--out", str(tmp_path / "r"), *args], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert needle in proc.stderr
    assert len(proc.stderr.strip().splitlines()) <= 2  # argparse's usage line + the error


@pytest.mark.parametrize("seed", [1, 5])
def test_passers_hold_the_axis_on_a_vehicle_whose_reported_velocity_is_biased(tmp_path, seed) -> None:
    """PX4 SIH reports a velocity its own position does not follow (about 0.25 m/s over ~3 s):
    flying that estimate, a passer drifts while its velocity reads steady. The axis pull must
    still bring every passer to the plane on the axis: mean offset within 0.1 m (the pull at
    ω = 1 rad/s left 0.13-0.15 m on these seeds, and up to 0.4 m on real PX4), none beyond 0.25 m."""
    from dgf_mav.analysis.crossings import crossing_table

    out = tmp_path / "run"
    metrics = run_sim(TWO_HOLES, seed=seed, out_dir=out, vehicle="px4_sih", link=LinkModel(report_bias=0.25))
    assert metrics["success"] and metrics["wall_crashes"] == 0 and metrics["collisions"] == 0
    offsets = [abs(r["est_offset"]) for r in crossing_table(out)]
    assert len(offsets) == TWO_HOLES.swarm.count
    assert np.mean(offsets) <= 0.10 and max(offsets) <= 0.25, offsets


def test_a_report_bias_out_of_range_is_refused() -> None:
    with pytest.raises(ValueError, match="report bias"):
        LinkModel(report_bias=3.0)
    r = subprocess.run([sys.executable, "-m", "dgf_mav", "sim", str(ROOT / "missions" / "two_holes.yaml"),
                        "--vehicle", "px4_sih", "--report-bias", "-1"], capture_output=True, text=True)
    assert r.returncode == 2 and "--report-bias" in r.stderr and "Traceback" not in r.stderr
