"""Random mutations of valid missions: a valid Mission or one clean MissionError, never a crash."""
import copy
import math
from pathlib import Path

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dgf_mav.errors import MissionError
from dgf_mav.mission import Mission, parse_mission

ROOT = Path(__file__).resolve().parents[2]
BASES = [yaml.safe_load(p.read_text()) for p in sorted((ROOT / "missions").glob("*.yaml"))]

junk = st.one_of(
    st.none(), st.booleans(), st.integers(-10**12, 10**12), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12), st.lists(st.floats(allow_nan=True), max_size=4),
    st.dictionaries(st.text(max_size=5), st.integers(), max_size=3),
)


def paths(node, prefix=()):
    """Every (path, value) inside a nested dict/list."""
    yield prefix, node
    if isinstance(node, dict):
        for key, value in node.items():
            yield from paths(value, prefix + (key,))
    elif isinstance(node, list):
        for index, value in enumerate(node):
            yield from paths(value, prefix + (index,))


def set_at(root, path, value):
    node = root
    for part in path[:-1]:
        node = node[part]
    node[path[-1]] = value


def delete_at(root, path):
    node = root
    for part in path[:-1]:
        node = node[part]
    del node[path[-1]]


@st.composite
def mutated_mission(draw):
    data = copy.deepcopy(draw(st.sampled_from(BASES)))
    for _ in range(draw(st.integers(1, 4))):
        all_paths = [p for p, _ in paths(data) if p]
        if not all_paths:
            break
        path = draw(st.sampled_from(all_paths))
        action = draw(st.sampled_from(["replace", "delete", "scale", "add_key"]))
        try:
            if action == "replace":
                set_at(data, path, draw(junk))
            elif action == "delete":
                delete_at(data, path)
            elif action == "scale":
                node = data
                for part in path[:-1]:
                    node = node[part]
                value = node[path[-1]]
                if isinstance(value, (int, float)) and not isinstance(value, bool):
                    node[path[-1]] = value * draw(st.sampled_from([-1, 0, 0.01, 1e9, math.nan]))
            else:
                node = data
                for part in path[:-1]:
                    node = node[part]
                if isinstance(node, dict):
                    node[draw(st.text(min_size=1, max_size=6))] = draw(junk)
        except (KeyError, IndexError, TypeError):
            pass
    return data


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated_mission())
def test_mutated_missions_validate_or_fail_in_one_line(data):
    try:
        mission = parse_mission(data, source="fuzz.yaml")
    except MissionError as err:
        text = str(err)
        assert text.startswith("fuzz.yaml: ")
        assert "\n" not in text
    else:
        assert isinstance(mission, Mission)
        for hole in mission.holes:
            assert math.isfinite(hole.width) and hole.width > mission.vehicle.width
        assert all(math.isfinite(v) for t in mission.targets.values() for v in t)


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=200))
def test_arbitrary_yaml_text_never_crashes(tmp_path_factory, text):
    from dgf_mav.mission import load_mission

    path = tmp_path_factory.mktemp("m") / "x.yaml"
    path.write_text(text)
    try:
        load_mission(path)
    except MissionError as err:
        assert "\n" not in str(err)
