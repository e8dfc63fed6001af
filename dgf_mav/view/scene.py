"""What the page draws, in one JSON shape for live flights and replays alike.

:func:`scene` is the static part, sent once: walls broken at their holes, holes with their
wall's direction (so the page can draw the opening), targets and the geofence. :func:`passage`
is the game state the page shows per hole, derived from one frame's vehicles: who holds the
passage right (S3 and not yet through), who queues (S4), ordered by distance to the hole,
and how many are through. It is derived here rather than sent by the flight so a replay of
any record, old or partial, shows exactly what a live page showed.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["STATE_NAMES", "passage", "scene"]

STATE_NAMES = ("flock", "S1", "S2", "S3 pass", "S4 wait")
PASSING, WAITING = 3, 4


def _fence(mission: Any) -> list[list[float]]:
    from dgf_mav.flight.safety import mission_fence

    return [[round(float(a), 3), round(float(b), 3)] for a, b in mission_fence(mission)]


def scene(mission: Any, hole_names: list[str] | None = None) -> dict[str, Any]:
    """The mission frame as drawable geometry ([north, east] metres)."""
    walls, holes = [], []
    names = list(hole_names) if hole_names else [h.name for h in mission.holes]
    for w, wall in enumerate(mission.walls):
        start, end = np.asarray(wall.start, float), np.asarray(wall.end, float)
        length = float(np.linalg.norm(end - start))
        tangent = (end - start) / length
        gaps = sorted((float((np.asarray(h.center, float) - start) @ tangent) - h.width / 2,
                       float((np.asarray(h.center, float) - start) @ tangent) + h.width / 2) for h in wall.holes)
        solid, cursor = [], 0.0
        for lo, hi in [*gaps, (length, length)]:
            if lo > cursor:
                a, b = start + tangent * cursor, start + tangent * lo
                solid.append([[round(float(a[0]), 3), round(float(a[1]), 3)],
                              [round(float(b[0]), 3), round(float(b[1]), 3)]])
            cursor = max(cursor, hi)
        walls.append({"start": list(map(float, wall.start)), "end": list(map(float, wall.end)), "solid": solid})
        for h in wall.holes:
            holes.append({"name": h.name, "center": list(map(float, h.center)), "width": float(h.width),
                          "wall": w, "tangent": [round(float(tangent[0]), 6), round(float(tangent[1]), 6)]})
    order = {name: i for i, name in enumerate(names)}
    holes.sort(key=lambda h: order.get(h["name"], len(order)))
    targets = [{"name": name, "at": [float(t[0]), float(t[1])]} for name, t in mission.targets.items()]
    return {"mission": mission.name, "holes": holes, "hole_names": names, "walls": walls, "targets": targets,
            "fence": _fence(mission), "vehicle_width": float(mission.vehicle.width),
            "dt": float(mission.control.dt), "max_speed": float(mission.control.max_speed),
            "states": list(STATE_NAMES)}


def passage(frame: dict[str, Any], holes: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per hole: ``holder`` (ids with the passage right), ``queue`` (waiting ids, nearest
    first) and ``passed`` (through via this hole)."""
    out: dict[str, dict[str, Any]] = {h["name"]: {"holder": [], "queue": [], "passed": 0} for h in holes}
    centres = {h["name"]: h["center"] for h in holes}
    waiting: dict[str, list[tuple[float, int]]] = {name: [] for name in out}
    for v in frame.get("vehicles", ()):
        name = v.get("hole")
        if name not in out:
            continue
        if v.get("passed"):
            out[name]["passed"] += 1
            continue
        state = v.get("state")
        if state == PASSING:
            out[name]["holder"].append(v["id"])
        elif state == WAITING:
            q, c = v.get("q") or (math.nan, math.nan), centres[name]
            d = math.hypot(float(q[0]) - c[0], float(q[1]) - c[1])
            waiting[name].append((d if math.isfinite(d) else math.inf, v["id"]))
    for name, items in waiting.items():
        out[name]["queue"] = [i for _, i in sorted(items)]
    return out
