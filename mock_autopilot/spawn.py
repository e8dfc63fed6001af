"""Where the vehicles stand at power-on: spawn points as data, in the mission frame.

Why data and not a mission: the mock knows nothing of missions, so any ground station can
place it. A positions file is a JSON or YAML list of ``[north, east]`` metres about the
mission-frame origin (given separately as LAT,LON,ALT). ``from_mission`` is a convenience
for when dgf-mav is installed: it asks dgf-mav for exactly the points its ``sim`` uses, and
says so in one line when dgf-mav is not there.
"""
from __future__ import annotations

import importlib
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from mock_autopilot.errors import BadInput

__all__ = ["from_mission", "line_spawn", "load_positions", "parse_positions", "write_positions"]

Origin = tuple[float, float, float]


def line_spawn(count: int, spacing: float = 6.0) -> np.ndarray:
    """Default placement without positions: a row along east, ``spacing`` metres apart."""
    spawn = np.zeros((count, 2))
    spawn[:, 1] = np.arange(count) * spacing
    return spawn


def parse_positions(data: Any, *, where: str = "positions") -> np.ndarray:
    """``(n, 2)`` array from a list of ``[north, east]`` pairs of finite numbers."""
    if not isinstance(data, list) or not data:
        raise BadInput(f"{where}: expected a non-empty list of [north, east] pairs")
    out = np.zeros((len(data), 2))
    for k, item in enumerate(data):
        if not isinstance(item, (list, tuple)) or len(item) != 2:
            raise BadInput(f"{where}: item {k} is not a [north, east] pair: {item!r}")
        for j, value in enumerate(item):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise BadInput(f"{where}: item {k} has a non-numeric or non-finite coordinate: {item!r}")
            out[k, j] = float(value)
    return out


def load_positions(path: str | Path) -> np.ndarray:
    """Read a positions file (JSON, or YAML for ``.yaml``/``.yml``; JSON is valid YAML too)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as err:
        raise BadInput(f"cannot read positions file {p}: {err.strerror or err}") from None
    except UnicodeDecodeError:
        raise BadInput(f"positions file {p} is not UTF-8 text") from None
    try:
        data = json.loads(text) if p.suffix.lower() == ".json" else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as err:
        first = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise BadInput(f"positions file {p} does not parse: {first}") from None
    return parse_positions(data, where=str(p))


def write_positions(path: str | Path, positions: np.ndarray | list) -> Path:
    """Write ``[north, east]`` pairs as JSON (what ``dgf-mav fly`` hands the embedded mock)."""
    p = Path(path)
    rows = [[float(n), float(e)] for n, e in np.asarray(positions, dtype=float).reshape(-1, 2)]
    p.write_text(json.dumps(rows) + "\n", encoding="utf-8")
    return p


def from_mission(mission: Any, count: int | None) -> tuple[np.ndarray, Origin, int]:
    """Spawn points, origin and swarm size of a dgf-mav mission (an object or a file path).

    Imported at call time by name: the mock has no dependency on dgf-mav, this is only a
    shortcut for users who have both.
    """
    try:
        schema = importlib.import_module("dgf_mav.mission.schema")
        scenario = importlib.import_module("dgf_mav.mission.scenario")
        errors = importlib.import_module("dgf_mav.errors")
    except ImportError:
        raise BadInput("--spawn MISSION needs dgf-mav installed; without it pass --positions FILE "
                       "and --origin LAT,LON,ALT") from None
    if isinstance(mission, (str, Path)):
        try:
            mission = schema.load_mission(mission)
        except errors.DgfMavError as err:  # its one-line MissionError (unreadable or invalid file)
            raise BadInput(f"--spawn: {err}") from None
    n = int(count) if count is not None else int(mission.swarm.count)
    spawn = np.asarray(scenario.initial_positions(mission, n=n), dtype=float).reshape(n, 2)
    o = mission.origin
    return spawn, (float(o.lat), float(o.lon), float(o.alt)), n
