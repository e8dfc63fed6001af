"""Mission → core objects: the one place that knows both the YAML schema and the core types.

Keeping this out of the core lets the core stay free of pydantic and files; keeping it out of
the drivers means ``sim`` and ``fly`` cannot build the controller differently.
"""
from __future__ import annotations

import numpy as np

from dgf_mav.core import Controller, FlockingParams, GameParams, Scene
from dgf_mav.core.spawn import spawn_positions
from dgf_mav.mission.schema import Mission

ALGORITHMS = ("dgf", "flocking")


def scene_for(mission: Mission) -> Scene:
    walls = [
        (wall.start, wall.end, [(h.name, h.center, h.width) for h in wall.holes]) for wall in mission.walls
    ]
    return Scene.build(walls, dict(mission.targets))


def flocking_params(mission: Mission) -> FlockingParams:
    return FlockingParams(**mission.flocking.model_dump())


def game_params(mission: Mission) -> GameParams:
    g = mission.game
    return GameParams(
        decision_distance=g.decision_distance,
        hole_trigger=g.hole_trigger,
        queue_radius=g.queue_radius,
        aim_beyond=g.aim_beyond,
        exit_clearance=g.exit_clearance,
        handover=g.handover,
        wait_attraction=g.wait_attraction,
        pass_gain=g.pass_gain,
        mode=g.mode,
        lane_start=g.lane_start,
        lane_spacing=g.lane_spacing,
        grant_gap=g.grant_gap,
        grant_horizon=g.grant_horizon,
        gate_margin=g.gate_margin,
        rebalance_margin=g.rebalance_margin,
        train=g.train,
    )


def wall_keep_out(mission: Mission) -> float:
    """Distance the wall barrier keeps UAV centres from solid wall parts (see mission.Control)."""
    if mission.control.wall_keep_out is not None:
        return mission.control.wall_keep_out
    narrowest = min(h.width for h in mission.holes)
    return min(mission.vehicle.width / 2 + 0.4, 0.9 * narrowest / 2)


def make_controller(mission: Mission, *, algo: str = "dgf", n: int | None = None) -> Controller:
    """The controller a mission describes, for ``n`` UAVs (default: the mission's count)."""
    return Controller(
        scene_for(mission),
        n if n is not None else mission.swarm.count,
        flocking=flocking_params(mission),
        game=game_params(mission),
        algo=algo,
        dt=mission.control.dt,
        wall_keep_out=wall_keep_out(mission),
    )


def initial_positions(mission: Mission, n: int | None = None, seed: int | None = None) -> np.ndarray:
    """Where the mission spawns its UAVs ([north, east], mission frame)."""
    spawn = mission.swarm.spawn
    count = n if n is not None else mission.swarm.count
    return spawn_positions(
        count,
        center=spawn.center,
        radius=spawn.radius,
        min_spacing=spawn.min_spacing,
        seed=spawn.seed if seed is None else seed,
    )
