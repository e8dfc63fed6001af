"""Wall-plane crossings: who went through which hole, who was pushed back.

The controller's own book-keeping (stage, last hole, assignment), kept apart from the games:
a UAV that crosses a wall plane inside an opening moves on to the next wall; outside, it is a
wall crash; crossing back through a hole undoes the crossing (counting is by UAV).
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from dgf_mav.core.obstacles import Scene

if TYPE_CHECKING:
    from dgf_mav.core.dgf import Controller

__all__ = ["crossing_along", "update_crossings"]


def update_crossings(ctrl: Controller, q: np.ndarray, s: np.ndarray, t: float, events: list[dict]) -> None:
    """Move UAVs that changed side of their next wall through a hole (or back) and report it."""
    prev = ctrl._prev_s
    if prev is None or not ((prev < 0) != (s < 0)).any():
        return
    scene = ctrl.scene
    walls = len(scene.walls)
    for w in range(walls):
        fwd = np.flatnonzero((ctrl.stage == w) & (prev[:, w] < 0) & (s[:, w] >= 0))
        back = np.flatnonzero((ctrl.stage == w + 1) & (prev[:, w] >= 0) & (s[:, w] < 0))
        for idx, forward in ((fwd, True), (back, False)):
            if idx.size == 0:
                continue
            along = crossing_along(scene, ctrl._prev_q, q, prev, s, w, idx)
            hole = scene.opening_at(w, along)
            inside = (along >= 0) & (along <= scene.walls[w].length)
            for k, i in enumerate(idx):
                if not inside[k]:
                    continue  # went around the end of the wall: not a crossing
                name = scene.holes[hole[k]].name if hole[k] >= 0 else None
                ctrl._version += 1
                if forward:
                    ctrl.stage[i] = w + 1
                    ctrl.last_hole[i] = hole[k] if hole[k] >= 0 else ctrl.hole[i]
                    if w + 1 < walls:
                        ctrl.hole[i] = -1
                    events.append({"t": t, "kind": "cross" if hole[k] >= 0 else "wall_crash",
                                   "uav": int(i), "hole": name, "wall": w})
                else:
                    ctrl.stage[i] = w
                    ctrl.hole[i] = ctrl.last_hole[i]
                    events.append({"t": t, "kind": "pushed_back", "uav": int(i), "hole": name, "wall": w})

def crossing_along(scene: Scene, prev_q: np.ndarray, q: np.ndarray, prev: np.ndarray, s: np.ndarray, w: int,
                   idx: np.ndarray) -> np.ndarray:
    """Along-wall coordinate where the step from the previous position crossed the plane."""
    wall = scene.walls[w]
    s0, s1 = prev[idx, w], s[idx, w]
    denom = s0 - s1
    frac = np.where(np.abs(denom) > 1e-12, s0 / np.where(np.abs(denom) > 1e-12, denom, 1.0), 1.0)
    q0 = prev_q[idx]
    crossing = q0 + frac[:, None] * (q[idx] - q0)
    return (crossing - wall.start) @ wall.tangent
