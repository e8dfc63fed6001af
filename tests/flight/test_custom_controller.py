"""A controller of the user's own (examples/custom_controller.py) flies through the same
interface as DGF: in sim, and over MAVLink on the mock with the same predictor and envelope."""
from __future__ import annotations

import importlib.util
import sys

import pytest

import dgf_mav
from dgf_mav.mission import load_mission

from .harness import MISSION, ROOT, fly, read_events


def _example():
    spec = importlib.util.spec_from_file_location("custom_controller", ROOT / "examples" / "custom_controller.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_custom_controller_in_sim_gets_through_and_is_recorded(tmp_path) -> None:
    ex = _example()
    mission = load_mission(ROOT / "missions" / "three_holes.yaml").with_overrides(**{"swarm.count": 6})
    m = dgf_mav.run_sim(mission, controller=ex.WaypointController, out_dir=tmp_path / "sim")
    assert m["passed"] == 6 and m["wall_crashes"] == 0 and m["collisions"] == 0
    assert m["algo"] == "WaypointController"
    rec = dgf_mav.read_record(tmp_path / "sim")
    assert rec.metrics["passed"] == 6


def test_controller_that_is_not_one_is_refused() -> None:
    mission = load_mission(MISSION)
    with pytest.raises(TypeError, match="step"):
        dgf_mav.run_sim(mission, controller=lambda m, n: object())


@pytest.mark.slow
@pytest.mark.timeout(240)
async def test_custom_controller_flies_the_mock_with_the_safety_envelope(tmp_path) -> None:
    ex = _example()
    made = []

    def factory(mission, n):
        made.append(ex.WaypointController(mission, n))
        return made[-1]
    flight, rec, error, result, _ = await fly(tmp_path, n=3, controller=factory, timeout=200)
    assert error is None, error
    assert made and flight.controller is made[0]
    assert result["passed"] == 3 and result["wall_crashes"] == 0 and result["algo"] == "WaypointController"
    kinds = [e["kind"] for e in read_events(flight.out_dir)]
    assert "envelope" in kinds and "dgf_end" in kinds and "hold" in kinds
