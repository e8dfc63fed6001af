"""Mission → core objects: the one place that knows both the YAML schema and the core types.

Keeping this out of the core lets the core stay free of pydantic and files; keeping it out of
the drivers means ``sim`` and ``fly`` cannot build the controller differently.
"""
from __future__ import annotations

import numpy as np

from dgf_mav.core import Controller, FlockingParams, GameParams, Scene
from dgf_mav.core.separation import Braking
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


def separation_floor(mission: Mission, algo: str = "dgf") -> float:
    """Distance the separation barrier keeps pairs apart (see mission.Control); 0 = off."""
    if mission.control.separation_floor is not None:
        return mission.control.separation_floor
    if algo != "dgf" or mission.game.mode != "pipelined":
        return 0.0
    return 0.89 * mission.flocking.d


def ideal_braking(mission: Mission, n: int) -> Braking:
    """The braking figures of the simulator's ideal vehicle: one cycle of lag and half the
    mission's acceleration limit (the other half stays for the flocking terms)."""
    return Braking.uniform(n, lag=mission.control.dt, decel=0.5 * mission.control.max_accel)


def make_controller(mission: Mission, *, algo: str = "dgf", n: int | None = None) -> Controller:
    """The controller a mission describes, for ``n`` UAVs (default: the mission's count)."""
    count = n if n is not None else mission.swarm.count
    controller = Controller(
        scene_for(mission),
        count,
        flocking=flocking_params(mission),
        game=game_params(mission),
        algo=algo,
        dt=mission.control.dt,
        wall_keep_out=wall_keep_out(mission),
        separation_floor=separation_floor(mission, algo),
        braking=ideal_braking(mission, count),
        max_accel=mission.control.max_accel,
    )
    controller.set_braking(controller.braking, max_closing=2.0 * mission.control.max_speed)
    return controller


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
