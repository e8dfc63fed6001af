"""The mock's physics reproduces the stored profiles (no SITL needed).

Two checks per shipped profile, on the excitation script flown on the physics directly:
the mock's velocity equals the product's model of the same parameters (two implementations
of one model must agree), and its step figures are those the real autopilot showed when the
profile was identified (stored in the profile), within the acceptance tolerances.
"""
from __future__ import annotations

from importlib import resources
from pathlib import Path

import pytest

from dgf_mav.identify.fit import model_error
from dgf_mav.identify.profile import SHIPPED, load_profile
from dgf_mav.identify.script import short_script
from dgf_mav.identify.steps import step_figures, summarise
from mock_autopilot.response import IDEAL, load_response
from tests.identify.drive import drive

pytestmark = pytest.mark.cpu_bound  # steps the physics directly: no socket, no clock


def _close(mock: float | None, real: float | None, rel: float) -> bool:
    if real is None or mock is None:
        return mock is real
    return abs(mock - real) <= rel * real


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_mock_physics_is_the_profiles_model(name: str) -> None:
    rec = drive(short_script(), load_response(name))
    mock_file = Path(str(resources.files("mock_autopilot.profiles").joinpath(SHIPPED[name])))
    rms_h, rms_v = model_error(rec, load_profile(mock_file).params)  # the mock's own file: see its PX4 note
    assert rms_h <= 0.03 and rms_v <= 0.03, (rms_h, rms_v)


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_mock_steps_match_what_the_real_autopilot_did(name: str) -> None:
    real = load_profile(Path(str(resources.files("mock_autopilot.profiles").joinpath(SHIPPED[name])))).steps
    mock = summarise(step_figures(drive(short_script(), load_response(name)), 2.0))
    assert _close(mock["t63_s"], real["t63_s"], 0.2), (mock, real)
    assert _close(mock["stop_s"], real["stop_s"], 0.2), (mock, real)
    assert abs(mock["reached_ms"] - real["reached_ms"]) <= 0.1, (mock, real)


def test_px4_mock_falls_short_and_trails_where_the_ideal_one_does_not() -> None:
    px4 = summarise(step_figures(drive(short_script(), load_response("px4_sih")), 2.0))
    ideal = summarise(step_figures(drive(short_script(), IDEAL), 2.0))
    assert ideal["reached_ms"] >= 1.99 and ideal["stop_s"] < 1.0
    assert px4["t63_s"] > 2 * ideal["t63_s"] and px4["stop_s"] > 4 * ideal["stop_s"]
