"""Initial swarm placement: uniform in a disk with a minimum spacing (the paper's set-up).

Deterministic for a seed, so the simulator, the mock autopilot's ``--spawn`` and the tests all
place vehicle i at the same point. Dart throwing with a spatial hash keeps it O(N).
"""
from __future__ import annotations

import math

import numpy as np


def default_spawn_radius(count: int) -> float:
    """The paper's disk: radius 2.5·√N metres."""
    return 2.5 * math.sqrt(count)


def spawn_positions(
    count: int,
    *,
    center: tuple[float, float] = (0.0, 0.0),
    radius: float | None = None,
    min_spacing: float = 2.5,
    seed: int = 0,
    max_tries: int = 200,
) -> np.ndarray:
    """``(count, 2)`` positions [north, east]; raise ``ValueError`` if the disk is too small."""
    radius = default_spawn_radius(count) if radius is None else radius
    rng = np.random.default_rng(seed)
    cell = min_spacing / math.sqrt(2.0)
    grid: dict[tuple[int, int], int] = {}
    points = np.empty((count, 2))
    placed = 0
    budget = max_tries * count + 1000
    batch = 256
    while placed < count:
        if budget <= 0:
            raise ValueError(
                f"cannot place {count} vehicles {min_spacing} m apart in a disk of radius {radius:.1f} m"
            )
        budget -= batch
        r = radius * np.sqrt(rng.random(batch))
        theta = 2.0 * math.pi * rng.random(batch)
        for x, y in zip(r * np.cos(theta), r * np.sin(theta)):
            gx, gy = int(math.floor(x / cell)), int(math.floor(y / cell))
            ok = True
            for ix in range(gx - 2, gx + 3):
                for iy in range(gy - 2, gy + 3):
                    j = grid.get((ix, iy))
                    if j is not None and (points[j, 0] - x) ** 2 + (points[j, 1] - y) ** 2 < min_spacing**2:
                        ok = False
                        break
                if not ok:
                    break
            if ok:
                grid[(gx, gy)] = placed
                points[placed] = (x, y)
                placed += 1
                if placed == count:
                    break
    return points + np.asarray(center, dtype=float)
