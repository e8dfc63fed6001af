"""The sweep grid from command-line text: every value checked before one simulation starts.

A typo in the 40th grid point should not surface an hour in, so each override key is tried
on the mission up front (``Mission.with_overrides`` knows which dotted paths exist), and
values, seeds and keys fail as one :class:`InputError` line.
"""
from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass
from typing import Any

from dgf_mav.errors import InputError, MissionError

DECISION = "game.decision_distance"
COUNT = "swarm.count"
_KEY = re.compile(r"^[a-z_][a-z0-9_]*(\.[a-z_][a-z0-9_]*)+$")


def parse_number(text: str, *, what: str) -> int | float:
    token = text.strip()
    try:
        return int(token)
    except ValueError:
        pass
    try:
        value = float(token)
    except ValueError:
        raise InputError(f"{what}: {token!r} is not a number") from None
    if not math.isfinite(value):
        raise InputError(f"{what}: {token!r} is not a finite number")
    return value


def parse_values(text: str, *, what: str) -> list[int | float]:
    """``10,20,40`` → [10, 20, 40]; duplicates removed, order kept."""
    parts = [p for p in text.split(",")]
    if not text.strip() or any(not p.strip() for p in parts):
        raise InputError(f"{what}: expected comma-separated numbers like 10,20,40, got {text!r}")
    values = [parse_number(p, what=what) for p in parts]
    return list(dict.fromkeys(values))


def parse_seeds(text: str) -> list[int]:
    """``0-4`` or ``0,1,2`` or a mix ``0-2,7``."""
    seeds: list[int] = []
    for part in text.split(","):
        token = part.strip()
        m = re.fullmatch(r"(\d+)(?:-(\d+))?", token)
        if not m:
            raise InputError(f"--seeds: expected e.g. 0-4 or 0,1,2, got {text!r}")
        lo, hi = int(m[1]), int(m[2] if m[2] is not None else m[1])
        if hi < lo:
            raise InputError(f"--seeds: range {token} runs backwards")
        if hi - lo >= 10_000:
            raise InputError(f"--seeds: range {token} is too long")
        seeds.extend(range(lo, hi + 1))
    return list(dict.fromkeys(seeds))


def parse_set(text: str) -> tuple[str, list[int | float]]:
    """``game.hole_trigger=8,10,12`` → (key, values)."""
    key, sep, values = text.partition("=")
    key = key.strip()
    if not sep or not _KEY.match(key):
        raise InputError(f"--set: expected KEY=V1,V2 with a dotted mission key like game.hole_trigger=8,10, "
                         f"got {text!r}")
    return key, parse_values(values, what=f"--set {key}")


@dataclass(frozen=True)
class Grid:
    """Named axes (dotted mission keys) crossed with seeds; ``points`` is the run list."""

    axes: dict[str, list[int | float]]
    seeds: list[int]

    @property
    def points(self) -> list[dict[str, Any]]:
        keys = list(self.axes)
        combos = itertools.product(*(self.axes[k] for k in keys), self.seeds)
        return [{**dict(zip(keys, combo[:-1])), "seed": combo[-1]} for combo in combos]

    @property
    def swept(self) -> list[str]:
        """Axes with more than one value: the x axis and the line families of the plot."""
        return [k for k, v in self.axes.items() if len(v) > 1]


def build_grid(mission: Any, *, decision: list[int | float] | None, counts: list[int | float] | None,
               sets: list[tuple[str, list[int | float]]], seeds: list[int] | None) -> Grid:
    axes: dict[str, list[int | float]] = {}
    if decision:
        axes[DECISION] = decision
    if counts:
        if any(not isinstance(c, int) or c <= 0 for c in counts):
            raise InputError(f"--n: swarm sizes must be positive integers, got {counts}")
        axes[COUNT] = counts
    for key, values in sets:
        if key in axes:
            raise InputError(f"--set {key}: given twice (or also as --decision-distance/--n)")
        axes[key] = values
    if key_seed := next((k for k in axes if k == "swarm.spawn.seed"), None):
        raise InputError(f"--set {key_seed}: use --seeds")
    for key, values in axes.items():
        for value in values:
            try:
                mission.with_overrides(**{key: value})
            except MissionError as err:
                raise InputError(f"--set {key}={value}: {str(err).removeprefix('<overrides>: ')}") from None
    grid = Grid(axes=axes, seeds=seeds if seeds else [mission.swarm.spawn.seed])
    if len(grid.points) > 100_000:
        raise InputError(f"the grid has {len(grid.points)} runs; split it up")
    return grid
