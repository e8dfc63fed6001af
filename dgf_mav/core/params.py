"""The controller's vocabulary: motion states, game parameters and one step's output.

Kept apart from the controller so drivers, recorders and views can name states and build
parameters without importing the control law.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from dgf_mav.core.flocking import FlockingParams
from dgf_mav.core.games import TABLE_2, TABLE_3, TABLE_4, BimatrixGame
from dgf_mav.core.passage import LaneConfig

__all__ = ["MODES", "GameParams", "MotionState", "StepOutput"]

MODES = ("pipelined", "paper")


class MotionState(IntEnum):
    FLOCK = 0  # before the first-level game: heading for the targets' centroid
    S1 = 1  # heading for its hole's target (the first hole of its wall)
    S2 = 2  # heading for its hole's target (any other hole of its wall)
    S3 = 3  # granted passage: no inter-UAV force, drawn through the hole
    S4 = 4  # waiting in the hole's queue: no target attraction, damped


@dataclass(frozen=True)
class GameParams:
    decision_distance: float = 40.0
    hole_trigger: float = 10.0
    queue_radius: float = 10.0
    aim_beyond: float = 2.0
    exit_clearance: float = 6.0
    handover: float = 0.0  # next passage is granted once the passer is this far past the wall
                           # (negative: that far before it, so passages overlap)
    wait_attraction: float = 0.0  # S4 target attraction, 0 = the paper's (damping only)
    pass_gain: float = 1.0  # multiplies cqγ for the passing UAV (S3)
    mode: str = "pipelined"  # "paper": one passer per hole, next granted once it crossed
    lane_start: float | None = None  # pipelined: lane entry this far before the hole (None = d)
    lane_spacing: float | None = None  # pipelined: slot spacing along the lane (None = d)
    grant_gap: float | None = None  # pipelined: predicted passer separation to grant (None = 0.95 d)
    grant_horizon: float = 6.0  # pipelined: seconds the grant prediction looks ahead
    gate_margin: float = 0.5  # pipelined: the hole gate stops others this far before the slab
    rebalance_margin: int = 3  # pipelined: re-balance a wall's queues differing by this many
    train: int = 2  # pipelined: at most this many passers of one hole still before its wall
    assignment_tables: tuple[BimatrixGame, BimatrixGame] = (TABLE_2, TABLE_3)
    passage_table: BimatrixGame = TABLE_4

    def lane_config(self, flocking: FlockingParams) -> LaneConfig:
        """The pipelined lengths with the ``None`` defaults resolved from the lattice spacing d."""
        d = flocking.d
        return LaneConfig(
            lane_start=d if self.lane_start is None else self.lane_start,
            lane_spacing=d if self.lane_spacing is None else self.lane_spacing,
            grant_gap=0.95 * d if self.grant_gap is None else self.grant_gap,
            horizon=self.grant_horizon, gate_margin=self.gate_margin,
            rebalance_margin=self.rebalance_margin, train=self.train, exit_clearance=self.exit_clearance,
            queue_radius=self.queue_radius, pass_gain=self.pass_gain,
        )


@dataclass
class StepOutput:
    u: np.ndarray
    state: np.ndarray
    hole: np.ndarray
    through: np.ndarray
    u_alpha: np.ndarray
    u_beta: np.ndarray
    u_gamma: np.ndarray
    events: list[dict] = field(default_factory=list)
