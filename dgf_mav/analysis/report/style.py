"""Colours and the mission drawing every map panel shares, so all figures read the same way."""
from __future__ import annotations

from typing import Any

import numpy as np

STATE_COLOURS = ("#8c8c8c", "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728")  # flock, S1, S2, S3, S4
UNASSIGNED = "#8c8c8c"


def hole_colour(h: int) -> str:
    """Sub-swarm colour by hole; tab10 skipping grey so 'unassigned' stays distinct."""
    palette = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf", "#d62728")
    return UNASSIGNED if h < 0 else palette[h % len(palette)]


def vehicle_colours(final_hole: np.ndarray) -> list[str]:
    return [hole_colour(int(h)) for h in final_hole]


def draw_mission(ax: Any, mission: Any, *, labels: bool = True) -> None:
    """Walls as thick segments broken at the holes, targets as stars; east on x, north on y."""
    hole_index = {h.name: i for i, h in enumerate(mission.holes)}
    for wall in mission.walls:
        start, end = np.asarray(wall.start, float), np.asarray(wall.end, float)
        length = float(np.linalg.norm(end - start))
        tangent = (end - start) / length
        gaps = sorted(
            (float((np.asarray(h.center) - start) @ tangent) - h.width / 2,
             float((np.asarray(h.center) - start) @ tangent) + h.width / 2) for h in wall.holes)
        cursor = 0.0
        for lo, hi in [*gaps, (length, length)]:
            if lo > cursor:
                a, b = start + tangent * cursor, start + tangent * lo
                ax.plot([a[1], b[1]], [a[0], b[0]], color="black", lw=3, solid_capstyle="butt", zorder=3)
            cursor = max(cursor, hi)
        for hole in wall.holes:
            c = hole.center
            ax.plot([c[1]], [c[0]], marker="|", ms=8, color=hole_colour(hole_index[hole.name]), zorder=4)
            if labels:
                ax.annotate(hole.name, (c[1], c[0]), xytext=(4, 6), textcoords="offset points", fontsize=8,
                            color=hole_colour(hole_index[hole.name]), weight="bold")
    for name, (n, e) in mission.targets.items():
        colour = hole_colour(hole_index.get(name, -1))
        ax.plot([e], [n], marker="*", ms=13, color=colour, markeredgecolor="black", mew=0.6, zorder=5)
        if labels:
            ax.annotate(f"target {name}", (e, n), xytext=(6, -3), textcoords="offset points", fontsize=7)


def map_extent(view: Any, *, margin: float = 8.0) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper [north, east] corners of the flown area, targets and holes."""
    q = view.q.reshape(-1, 2)
    q = q[np.isfinite(q).all(axis=1)]
    pts = [q] if len(q) else []
    pts.append(np.array(list(view.mission.targets.values()), float))
    pts.append(np.array([h.center for h in view.mission.holes], float))
    allp = np.vstack(pts)
    return allp.min(axis=0) - margin, allp.max(axis=0) + margin


def map_limits(ax: Any, view: Any, *, margin: float = 8.0) -> None:
    """Frame the flown area and the targets, not the whole (often 200 m long) wall."""
    lo, hi = map_extent(view, margin=margin)
    ax.set_xlim(lo[1], hi[1])
    ax.set_ylim(lo[0], hi[0])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
