"""Where the UAVs through their last wall gather: one slot each, on an α-lattice about the target.

Olfati-Saber's γ term draws every UAV to the same target point, so the UAVs gathered there press
on each other: from 25 UAVs per target the outer rings squeezed pairs below d − δ in the
simulator (4.15 m at N=50, 3.73 m at N=100) and the crowd reached back to the exit, pushing a
UAV back through its hole (N=100). Here the k-th UAV through a hole is drawn to the k-th slot of
a block of slots d apart (rows (√3/2)·d apart, alternate rows offset by d/2), sized for the UAVs
assigned to that hole and centred on its target. Rows fill from the back, so an arriving UAV
never has to cross the ones already there, and the block moves back from the wall as far as
the UAVs leaving the hole need. Pipelined scheme only; the paper's scheme keeps the paper's γ.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["slot_offsets"]

_ROW = math.sqrt(3.0) / 2.0


def slot_offsets(rank: np.ndarray, count: np.ndarray, d: float, depth: np.ndarray | float = np.inf,
                 keep: float = 0.0) -> np.ndarray:
    """(along the wall, away from it) offset from the target of slot ``rank`` in a block for
    ``count`` UAVs; (K, 2) for K UAVs. A block whose front row would come nearer than ``keep``
    to the wall (the target is ``depth`` behind it) moves back until it does not: the UAVs
    leaving the hole must not meet the crowd's front."""
    count = np.maximum(count, 1)
    width = np.ceil(np.sqrt(count / _ROW)).astype(int)
    rows = np.ceil(count / width).astype(int)
    r = rank // width
    j = rank % width
    along = (j - (width - 1) / 2.0 + np.where(r % 2 == 0, 0.25, -0.25)) * d
    half = (rows - 1) / 2.0 * _ROW * d
    away = half - r * _ROW * d + np.maximum(keep - (np.asarray(depth) - half), 0.0)
    return np.stack([along, away], axis=1)
