"""Shipped response profiles: the mock carries the product's, and bad profiles are one-line errors."""
from __future__ import annotations

from importlib import resources
from pathlib import Path

import pytest
import yaml

from dgf_mav.errors import InputError
from dgf_mav.identify.profile import SHIPPED, dialect_profile, load_profile
from mock_autopilot.response import SHIPPED as MOCK_SHIPPED
from mock_autopilot.response import default_response, load_response

pytestmark = pytest.mark.cpu_bound  # profiles and models only: no socket, no clock


def test_the_mock_ships_the_products_profiles_byte_for_byte() -> None:
    """One model per autopilot for mock and predictor: the mock imitates what the predictor
    assumes, so a flight on the mock tests the model, and a SITL flight tests both against the
    real autopilot. (Two PX4 models, one each, were tried: docs/response-model.md.)"""
    assert SHIPPED == MOCK_SHIPPED
    for filename in SHIPPED.values():
        product = resources.files("dgf_mav.profiles").joinpath(filename).read_text()
        mock = resources.files("mock_autopilot.profiles").joinpath(filename).read_text()
        assert product == mock, f"{filename}: mock_autopilot/profiles differs from dgf_mav/profiles"


def test_the_shipped_px4_profile_is_the_loop_model() -> None:
    """PX4's is its velocity PID on a draggy point mass, not the two-mode model, because only
    the loop model is right in closed loop (docs/response-model.md)."""
    p = load_profile("px4_sih").params
    assert p.is_loop and p.loop_i > 0 and p.drag > 0
    assert p.gain == 1.0  # the integrator gets there


@pytest.mark.parametrize("package", ["dgf_mav.profiles", "mock_autopilot.profiles"])
@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_both_readers_agree_on_every_parameter(name: str, package: str) -> None:
    """The product and the mock read any profile file alike, either model structure."""
    path = Path(str(resources.files(package).joinpath(SHIPPED[name])))
    product = load_profile(path).params.as_dict()
    mock = load_response(str(path))
    assert {k: round(getattr(mock, k), 4) for k in product} == product


def test_the_shipped_ardupilot_profile_is_one_model_for_mock_and_predictor() -> None:
    product = load_profile("ardupilot_copter").params.as_dict()
    assert {k: round(getattr(load_response("ardupilot_copter"), k), 4) for k in product} == product


def test_each_dialect_and_firmware_defaults_to_its_own_profile() -> None:
    assert dialect_profile("px4").autopilot == "px4"
    assert dialect_profile("ardupilot").autopilot == "ardupilot"
    assert default_response("px4").name == load_profile("px4_sih").name
    assert default_response("ardupilot").name == load_profile("ardupilot_copter").name


def test_px4_profile_has_the_measured_shortfall_and_slow_tail() -> None:
    """PX4 SIH reaches only part of a step fast and creeps on: its P loop balances the drag
    short of the setpoint, and the integrator makes up the rest over seconds."""
    p = load_profile("px4_sih").params
    assert 0.55 < p.loop_p / (p.loop_p + p.drag) < 0.85
    assert (p.loop_p + p.drag) / p.loop_i > 4.0  # the integrator's time constant, seconds


BAD = {
    "missing.yaml": None,
    "notyaml.yaml": "response: [1, 2\n",
    "noblock.yaml": "profile: x\n",
    "unknown.yaml": "response: {delay: 0.1, warp: 3}\n",
    "range.yaml": "response: {fast_tau: -1}\n",
    "nan.yaml": "response: {fast_gain: .nan}\n",
    "text.yaml": "response: {delay: soon}\n",
    "model.yaml": "model: magic\nresponse: {delay: 0.1}\n",
    "mismatch.yaml": "model: delay+pid+drag\nresponse: {delay: 0.1}\n",
    "unmarked.yaml": "response: {loop_p: 2.0, drag: 0.9}\n",
}


@pytest.mark.parametrize("filename", sorted(BAD))
def test_bad_profile_files_are_refused_in_one_line(tmp_path, filename: str) -> None:
    path = tmp_path / filename
    if BAD[filename] is not None:
        path.write_text(BAD[filename])
    with pytest.raises(InputError) as product:
        load_profile(path)
    with pytest.raises(ValueError) as mock:
        load_response(str(path))
    for err in (product.value, mock.value):
        assert "\n" not in str(err) and str(path.name) in str(err)


@pytest.mark.parametrize("value", ["nope.yaml", "px4_sih,ideal"])
def test_mock_cli_refuses_a_bad_profile_list_in_one_line(value: str) -> None:
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "mock_autopilot", "--count", "3", "--profile", value],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "--profile" in proc.stderr


def test_mock_swarm_gives_each_vehicle_its_profile() -> None:
    from mock_autopilot.swarm import MockSwarm

    swarm = MockSwarm(count=3, base_port=1, local_port_base=4, autopilot=["px4", "ardupilot", "px4"],
                      responses=None)
    assert [r.name for r in swarm.physics.responses] == ["px4_sih", "ardupilot_copter", "px4_sih"]
    swarm = MockSwarm(count=2, base_port=1, local_port_base=4, responses=["ideal", "ardupilot_copter"])
    assert [r.name for r in swarm.physics.responses] == ["ideal", "ardupilot_copter"]


def test_a_mission_naming_a_missing_profile_is_refused_in_one_line(tmp_path) -> None:
    import yaml

    from tests.ground.conftest import MISSIONS, dgf_mav

    doc = yaml.safe_load((MISSIONS / "two_holes.yaml").read_text())
    doc.setdefault("vehicle", {})["response"] = str(tmp_path / "missing.yaml")
    mission = tmp_path / "m.yaml"
    mission.write_text(yaml.safe_dump(doc))
    proc = dgf_mav("fly", str(mission), "--n", "2", "--out", str(tmp_path / "rec"), "--quiet", timeout=120)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert "missing.yaml" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_the_predictor_follows_the_mission_profile_for_every_vehicle() -> None:
    from dgf_mav.flight.predictor import bind_profiles, make_predictor

    pred = make_predictor("model", response="ardupilot_copter")
    bind_profiles(pred, ["px4", "px4"])
    assert pred.labels == ["ardupilot_copter", "ardupilot_copter"]
    pred = make_predictor("model")
    bind_profiles(pred, ["px4", "ardupilot"])
    assert pred.labels == ["px4_sih", "ardupilot_copter"]
    assert float(pred.p["delay"][1]) == load_profile("ardupilot_copter").params.delay
