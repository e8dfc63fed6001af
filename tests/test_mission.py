"""Mission validation: every bad input is one line naming the file and the field."""
import copy
from pathlib import Path

import pytest
import yaml

from dgf_mav.errors import MissionError
from dgf_mav.mission import load_mission, parse_mission

ROOT = Path(__file__).resolve().parents[1]
BASE = yaml.safe_load((ROOT / "missions" / "two_holes.yaml").read_text())


def mutated(fn):
    data = copy.deepcopy(BASE)
    fn(data)
    return data


@pytest.mark.parametrize(
    "mutate, field, words",
    [
        (lambda d: d.update(bogus=1), "bogus", "unknown key"),
        (lambda d: d["flocking"].update(zz=0), "flocking.zz", "unknown key"),
        (lambda d: d["targets"].pop("A"), "targets", "no target for hole 'A'"),
        (lambda d: d["walls"][0]["holes"][0].update(width=1.5), "walls[0].holes[0].width", "not wider than the vehicle"),
        (lambda d: d["walls"][0]["holes"][0].update(center=[52.0, 15.0]), "walls[0].holes[0].center", "off its wall"),
        (lambda d: d["walls"][0]["holes"][0].update(center=[50.0, 99.0]), "walls[0].holes[0].center", "past the wall"),
        (lambda d: d["walls"][0].update(end=[50.0, -100.0]), "walls[0]", "degenerate wall"),
        (lambda d: d["control"].update(dt=float("nan")), "control.dt", "finite"),
        (lambda d: d["flocking"].update(c_alpha=float("inf")), "flocking.c_alpha", "finite"),
        (lambda d: d["walls"][0]["holes"][1].update(name="A"), "walls[0].holes[1].name", "duplicate"),
        (lambda d: d.update(vehicles=["serial:///dev/tty"] * 8), "vehicles", "bad URL"),
        (lambda d: d.update(vehicles=["udpin://0.0.0.0:14540"]), "vehicles", "1 endpoints for swarm.count = 8"),
        (lambda d: d["control"].update(dt=0), "control.dt", "greater than 0"),
        (lambda d: d["control"].update(dt=-0.1), "control.dt", "greater than 0"),
        (lambda d: d["swarm"].update(count=0), "swarm.count", "greater than 0"),
        (lambda d: d["walls"][0]["holes"][1].update(center=[50.0, 16.0]), "walls[0].holes", "overlap"),
        (lambda d: d.pop("walls"), "walls", "required"),
        (lambda d: d.update(targets={"A": [70, 15], "B": [70, -15], "C": [1, 1]}), "targets", "names no hole"),
        (lambda d: d["targets"].update(A=[30.0, 15.0]), "walls[0]", "both sides"),
    ],
)
def test_bad_missions_give_one_line_naming_file_and_field(mutate, field, words):
    with pytest.raises(MissionError) as info:
        parse_mission(mutated(mutate), source="m.yaml")
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"m.yaml: {field}")
    assert words in message


def test_minimal_mission_gets_paper_defaults():
    mission = parse_mission({
        "name": "tiny",
        "walls": [{"start": [30, -20], "end": [30, 20], "holes": [{"name": "H", "center": [30, 0], "width": 4}]}],
        "targets": {"H": [50, 0]},
    })
    assert mission.swarm.count == 8
    assert mission.flocking.c_beta == 12.0
    assert mission.control.dt == 0.05
    assert mission.game.decision_distance == 40.0


def test_file_errors(tmp_path):
    with pytest.raises(MissionError, match="no such mission file"):
        load_mission(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    with pytest.raises(MissionError, match=r"bad.yaml: line \d+"):
        load_mission(bad)
    scalar = tmp_path / "scalar.yaml"
    scalar.write_text("42\n")
    with pytest.raises(MissionError, match="must be a mapping"):
        load_mission(scalar)


def test_overrides_revalidate():
    mission = load_mission(ROOT / "missions" / "two_holes.yaml")
    assert mission.with_overrides(**{"game.decision_distance": 60.0}).game.decision_distance == 60.0
    with pytest.raises(MissionError, match="no such mission field"):
        mission.with_overrides(**{"game.nope": 1})
    with pytest.raises(MissionError, match="control.dt"):
        mission.with_overrides(**{"control.dt": -1})


@pytest.mark.parametrize("path", sorted((ROOT / "missions").glob("*.yaml")))
def test_bundled_missions_are_valid(path):
    assert load_mission(path).name == path.stem
