"""``import dgf_mav`` gives a Python user what the README promises, and each name works."""
import inspect


import dgf_mav
from dgf_mav import errors

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


def test_every_export_exists() -> None:
    for name in dgf_mav.__all__:
        assert getattr(dgf_mav, name) is not None, name
    assert {"load_mission", "Mission", "run_sim", "Flight", "FlightOptions", "read_record", "errors",
            "SwarmController", "StepOutput"} <= set(dgf_mav.__all__)


def test_the_exports_work_together(tmp_path) -> None:
    mission = dgf_mav.load_mission(ROOT / "missions" / "two_holes.yaml").with_overrides(**{"swarm.count": 4})
    assert isinstance(mission, dgf_mav.Mission)
    m = dgf_mav.run_sim(mission, out_dir=tmp_path / "r", duration=5.0)
    rec = dgf_mav.read_record(tmp_path / "r")
    assert rec.metrics["n"] == m["n"] == 4 and len(rec.samples) > 50
    flight = dgf_mav.Flight(mission, [dgf_mav.Endpoint("udpin", "127.0.0.1", 14540 + i) for i in range(4)],
                            options=dgf_mav.FlightOptions(time_scale=2.0))
    assert flight.n == 4 and isinstance(flight.controller, dgf_mav.SwarmController)
    assert "active" in inspect.signature(dgf_mav.SwarmController.step).parameters


def test_the_error_tree_is_complete_and_every_class_has_an_exit_code() -> None:
    classes = [getattr(errors, n) for n in errors.__all__]
    assert all(issubclass(c, errors.DgfMavError) for c in classes)
    assert {c.exit_code for c in classes} <= {1, 2, 3, 4}
    for c in classes:  # drawn in the module docstring
        assert c.__name__ in errors.__doc__, c.__name__
    assert errors.InternalError.exit_code == 4 and errors.LinkError.exit_code == 3
