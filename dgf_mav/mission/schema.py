"""Mission files: YAML in, a validated, immutable :class:`Mission` out.

Every rejection is one line naming the file and the field (``two_holes.yaml: walls[0].holes[1]
.width: ...``) because missions are written by hand and a traceback helps nobody. Geometry is
checked here, once, so the core can assume well-formed walls, holes and targets.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator
from pydantic.functional_validators import AfterValidator

from dgf_mav.errors import MissionError, UrlError
from dgf_mav.link.urls import parse_urls


def _finite(value: float) -> float:
    if not math.isfinite(value):
        raise ValueError("must be a finite number")
    return value


Finite = Annotated[float, AfterValidator(_finite)]
Positive = Annotated[float, AfterValidator(_finite), Field(gt=0)]
NonNegative = Annotated[float, AfterValidator(_finite), Field(ge=0)]
Point = tuple[Finite, Finite]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Origin(_Model):
    """Geodetic origin of the mission frame (local NED about this point)."""

    lat: Annotated[Finite, Field(ge=-90, le=90)] = 47.397742
    lon: Annotated[Finite, Field(ge=-180, le=180)] = 8.545594
    alt: Finite = 488.0


class Vehicle(_Model):
    width: Positive = 2.0  # R2: centres closer than this are a collision
    # Velocity-response profile for the predictor: px4_sih, ardupilot_copter or a profile file
    # (``dgf-mav identify``); None: each vehicle's dialect default.
    response: str | None = None


class Spawn(_Model):
    center: Point = (0.0, 0.0)
    radius: Positive | None = None  # None: 2.5 * sqrt(N), the paper's disk
    min_spacing: Positive = 2.5
    seed: Annotated[int, Field(ge=0)] = 0


class Swarm(_Model):
    count: Annotated[int, Field(gt=0, le=100_000)] = 8
    altitude: Positive = 10.0
    spawn: Spawn = Spawn()


class Hole(_Model):
    name: Annotated[str, Field(min_length=1, max_length=64)]
    center: Point
    width: Positive


class Wall(_Model):
    start: Point
    end: Point
    holes: Annotated[list[Hole], Field(min_length=1)]


class Flocking(_Model):
    """Olfati-Saber parameters; defaults are the paper's (docs/algorithm.md)."""

    d: Positive = 5.0
    r: Positive = 6.0
    d_obstacle: Positive = 1.5
    r_obstacle: Positive = 1.8
    c_alpha: Positive = 5.0
    c_beta: Positive = 12.0
    c_gamma: Positive = 1.0
    c_gamma_damping: Positive = 1.0 / 1.8
    epsilon: Positive = 0.1
    h_alpha: Annotated[Finite, Field(gt=0, lt=1)] = 0.2
    h_beta: Annotated[Finite, Field(gt=0, lt=1)] = 0.9
    a: Positive = 5.0
    b: Positive = 5.0

    @model_validator(mode="after")
    def _ranges(self) -> "Flocking":
        if self.r <= self.d:
            raise ValueError("r must be larger than d (interaction range beyond the lattice spacing)")
        if self.a > self.b:
            raise ValueError("a must not exceed b (Olfati-Saber: 0 < a <= b)")
        return self


class Game(_Model):
    decision_distance: Positive = 40.0  # D: first-level game when the front is this close
    hole_trigger: Positive = 10.0  # second-level game once a member is this close to its hole
    queue_radius: Positive = 10.0  # members within this of the hole play the passage game
    aim_beyond: NonNegative = 2.0  # S3 aim point beyond the hole centre, along the normal
    exit_clearance: NonNegative = 6.0  # a passing UAV keeps S3 until this far past the wall
    handover: Finite = 0.0  # the next UAV may start passing once the passer is this far past the
    # wall; negative values let it start while the passer is still that far before the wall
    wait_attraction: Annotated[Finite, Field(ge=0, le=1)] = 0.0  # S4 keeps this much target pull
    pass_gain: Positive = 1.0  # S3 target-attraction gain multiplier
    # Passage scheme: "pipelined" (ordered lanes, grants on predicted separation, hole gate,
    # re-balancing) or "paper" (one passer per hole, the next granted once it has crossed).
    # The keys below apply to pipelined only; None = derived from the flocking spacing d.
    mode: Literal["pipelined", "paper"] = "pipelined"
    lane_start: NonNegative | None = None  # lane entry this far before the hole (None = d)
    lane_spacing: Positive | None = None  # slot spacing along the lane (None = d)
    grant_gap: Positive | None = None  # predicted separation a grant needs (None = 0.95 d)
    grant_horizon: Positive = 6.0  # seconds the grant prediction looks ahead
    gate_margin: NonNegative = 0.5  # the hole gate stops others this far before the hole slab
    rebalance_margin: Annotated[int, Field(ge=1)] = 3  # re-balance queues differing by this many
    train: Annotated[int, Field(ge=1)] = 2  # passers of one hole still before its wall, at most


class Control(_Model):
    dt: Annotated[Positive, Field(le=1.0)] = 0.05
    duration_s: Positive = 160.0
    max_speed: Positive = 5.0
    max_accel: Positive = 8.0
    # Hard floor under uβ: approach speed toward solid wall parts is limited so a UAV never
    # closes within this distance of them. None = vehicle.width/2 + 0.4 m, capped at 90 % of
    # the narrowest hole's half-width; 0 turns it off (the paper's pure potential field).
    wall_keep_out: NonNegative | None = None
    # Separation barrier: no pair closes faster than the slower UAV can stop before this
    # distance. None = 0.89 d with the pipelined scheme (just above d − δ), off in paper mode
    # and plain flocking (their figures stay the paper's); 0 turns it off.
    separation_floor: NonNegative | None = None


class Safety(_Model):
    """Envelope the ground controller enforces (clamp, then hold the offender)."""

    geofence: list[Point] | None = None  # polygon [north, east]; None = box around the mission
    geofence_margin: NonNegative = 50.0  # box margin around walls, spawn and targets
    min_altitude: NonNegative = 2.0
    max_altitude: Positive = 120.0
    stale_after_s: Positive = 1.0
    # A vehicle reporting less battery than this (SYS_STATUS, percent) is taken out of the game
    # and told to hold where it is; the others fly around it. 0 turns the rule off.
    min_battery_pct: Annotated[NonNegative, Field(le=100)] = 20.0


class Mission(_Model):
    name: Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.-]+$")]
    origin: Origin = Origin()
    vehicle: Vehicle = Vehicle()
    swarm: Swarm = Swarm()
    vehicles: list[str] = []
    walls: Annotated[list[Wall], Field(min_length=1)]
    targets: dict[str, Point]
    flocking: Flocking = Flocking()
    game: Game = Game()
    control: Control = Control()
    safety: Safety = Safety()

    @field_validator("vehicles")
    @classmethod
    def _urls(cls, urls: list[str]) -> list[str]:
        try:
            parse_urls(urls)
        except UrlError as err:
            raise ValueError(str(err)) from None
        return urls

    @property
    def holes(self) -> list[Hole]:
        return [hole for wall in self.walls for hole in wall.holes]

    def with_overrides(self, **changes: Any) -> "Mission":
        """A copy with dotted-path overrides (``{"game.decision_distance": 60}``), revalidated."""
        data = self.model_dump()
        for dotted, value in changes.items():
            node = data
            *parents, leaf = dotted.split(".")
            for key in parents:
                if not isinstance(node.get(key), dict):
                    raise MissionError(f"override {dotted}: no such mission field")
                node = node[key]
            if leaf not in node:
                raise MissionError(f"override {dotted}: no such mission field")
            node[leaf] = value
        return parse_mission(data, source="<overrides>")


class _GeometryError(ValueError):
    def __init__(self, field: str, message: str) -> None:
        super().__init__(message)
        self.field = field


def check_geometry(mission: Mission) -> None:
    """Walls, holes and targets that the core can fly; raise with the offending field."""
    names: set[str] = set()
    width = mission.vehicle.width
    for w, wall in enumerate(mission.walls):
        start, end = np.asarray(wall.start), np.asarray(wall.end)
        length = float(np.linalg.norm(end - start))
        if length < 1e-6:
            raise _GeometryError(f"walls[{w}]", "degenerate wall: start and end coincide")
        tangent = (end - start) / length
        normal = np.array([-tangent[1], tangent[0]])
        spans = []
        for h, hole in enumerate(wall.holes):
            where = f"walls[{w}].holes[{h}]"
            if hole.name in names:
                raise _GeometryError(f"{where}.name", f"duplicate hole name {hole.name!r}")
            names.add(hole.name)
            if hole.width <= width:
                raise _GeometryError(
                    f"{where}.width",
                    f"hole {hole.name!r} is {hole.width} m wide, not wider than the vehicle ({width} m)",
                )
            rel = np.asarray(hole.center) - start
            off = abs(float(rel @ normal))
            along = float(rel @ tangent)
            if off > 1e-3 * max(1.0, length):
                raise _GeometryError(f"{where}.center", f"hole {hole.name!r} is {off:.3f} m off its wall")
            lo, hi = along - hole.width / 2, along + hole.width / 2
            if lo < 0 or hi > length:
                raise _GeometryError(f"{where}.center", f"hole {hole.name!r} extends past the wall's ends")
            spans.append((lo, hi, hole.name))
        spans.sort()
        for (lo1, hi1, n1), (lo2, _hi2, n2) in zip(spans, spans[1:]):
            if lo2 < hi1:
                raise _GeometryError(f"walls[{w}].holes", f"holes {n1!r} and {n2!r} overlap")
        sides = set()
        for hole in wall.holes:
            if hole.name not in mission.targets:
                raise _GeometryError("targets", f"no target for hole {hole.name!r}")
            side = float((np.asarray(mission.targets[hole.name]) - start) @ normal)
            if abs(side) < 1e-6:
                raise _GeometryError(f"targets.{hole.name}", "target lies on its wall")
            sides.add(side > 0)
        if len(sides) > 1:
            raise _GeometryError(f"walls[{w}]", "targets of one wall's holes lie on both sides of it")
        spawn_side = float((np.asarray(mission.swarm.spawn.center) - start) @ normal)
        if (spawn_side > 0) in sides and w == 0:
            raise _GeometryError("swarm.spawn.center", "the swarm spawns on the target side of the first wall")
    extra = set(mission.targets) - names
    if extra:
        raise _GeometryError("targets", f"target {sorted(extra)[0]!r} names no hole")
    safety = mission.safety
    if safety.min_altitude >= safety.max_altitude:
        raise _GeometryError("safety.min_altitude", "must be below safety.max_altitude")
    if not safety.min_altitude <= mission.swarm.altitude <= safety.max_altitude:
        raise _GeometryError("swarm.altitude", "outside safety.min_altitude..max_altitude")
    if safety.geofence is not None and len(safety.geofence) < 3:
        raise _GeometryError("safety.geofence", "a polygon needs at least 3 points")
    if mission.vehicles and len(parse_urls(mission.vehicles)) != mission.swarm.count:
        raise _GeometryError(
            "vehicles", f"{len(parse_urls(mission.vehicles))} endpoints for swarm.count = {mission.swarm.count}"
        )


def parse_mission(data: Any, *, source: str = "<mission>") -> Mission:
    """Validate already-loaded YAML data; raise :class:`MissionError` naming source and field."""
    if not isinstance(data, dict):
        raise MissionError(f"{source}: the mission must be a mapping of keys to values")
    try:
        mission = Mission.model_validate(data)
        check_geometry(mission)
        return mission
    except ValidationError as err:
        raise MissionError(f"{source}: {_first_error(err)}") from None
    except _GeometryError as err:
        raise MissionError(f"{source}: {err.field}: {err}") from None


def load_mission(path: str | Path) -> Mission:
    """Read and validate a mission file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise MissionError(f"{path}: no such mission file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise MissionError(f"{path}: cannot read: {err}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f"line {mark.line + 1}: " if mark is not None else ""
        problem = getattr(err, "problem", None) or "invalid YAML"
        raise MissionError(f"{path}: {where}{problem}") from None
    return parse_mission(data, source=str(path))


def _first_error(err: ValidationError) -> str:
    first = err.errors(include_url=False)[0]
    loc = ""
    for part in first["loc"]:
        loc += f"[{part}]" if isinstance(part, int) else (f".{part}" if loc else str(part))
    message = first["msg"].removeprefix("Value error, ")
    if first["type"] == "extra_forbidden":
        message = "unknown key"
    elif first["type"] == "missing":
        message = "required field missing"
    more = f" (and {err.error_count() - 1} more)" if err.error_count() > 1 else ""
    return f"{loc or 'mission'}: {message}{more}".replace("\n", " ")
