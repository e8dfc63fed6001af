"""First-level game: which hole of a wall each UAV flies to.

Two holes: the paper's paired 2×2 game (rounds pair the relatively closest with the relatively
farthest UAV, the bimatrix decides), the odd UAV out joins the smaller sub-swarm. More holes:
the paper has no game for them, so a balanced assignment by distance (Hungarian method) that
fills every hole to its fair share first. Also used to re-play the game for a queue's tail.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from dgf_mav.core.games import BimatrixGame, assignment_round

__all__ = ["assign_holes"]


def assign_holes(q: np.ndarray, targets: np.ndarray, holes: np.ndarray, counts: np.ndarray,
                 tables: tuple[BimatrixGame, BimatrixGame]) -> np.ndarray:
    """Hole for each UAV: the paper's paired 2×2 game for two holes, balanced otherwise."""
    if len(holes) == 1:
        return np.full(len(q), holes[0], dtype=np.int16)
    dist = np.linalg.norm(q[:, None, :] - targets[None], axis=2)
    if len(holes) == 2:
        first, second = tables
        side = assignment_round(dist[:, 0], dist[:, 1], closer_first=first, closer_second=second)
        counts = counts + np.bincount(side[side >= 0], minlength=2)
        for k in np.flatnonzero(side < 0):  # the odd one out joins the smaller sub-swarm
            pick = int(np.argmin(counts)) if counts[0] != counts[1] else int(np.argmin(dist[k]))
            side[k] = pick
            counts[pick] += 1
        return holes[side].astype(np.int16)
    # More than two holes: balanced assignment by distance (Hungarian method). Every hole
    # is filled to the floor of the fair share first; the remainder goes where it is cheap.
    total = int(counts.sum()) + len(q)
    share = total // len(holes)
    extra_cost = 1e6
    cols, costs = [], []
    for k in range(len(holes)):
        base = max(share - int(counts[k]), 0)
        for slot in range(base + 1):
            cols.append(k)
            costs.append(dist[:, k] + (extra_cost if slot == base else 0.0))
    cost = np.stack(costs, axis=1)
    rows, picked = linear_sum_assignment(cost)
    out = np.empty(len(q), dtype=np.int16)
    out[rows] = holes[np.array(cols)[picked]]
    return out
