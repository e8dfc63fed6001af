"""The safety envelope: last word on every setpoint before it goes on the wire.

The DGF core knows walls and neighbours but not the airspace we were given, and it trusts the
states it is fed. This module is the independent check that runs after guidance, on the
predicted states and the velocities about to be commanded:

* **Geofence** (``safety.geofence`` polygon, or a box ``geofence_margin`` around walls, spawn
  and targets): near the boundary the outward component of the commanded velocity is removed,
  so a vehicle slides along the fence instead of crossing it; a vehicle already outside is
  held (zero horizontal velocity) and reported.
* **Altitude**: no climbing above ``max_altitude``; below ``min_altitude`` in the DGF phase no
  further descent.
* **Separation**: pairs whose closest approach within ``horizon_s``, flying the commanded
  velocities from the predicted positions, falls below the vehicle width are both held (zero
  velocity: the vehicle brakes at its own limit) until the prediction clears with margin.

Pure functions over arrays do the geometry; :class:`SafetyEnvelope` only carries which
vehicles and pairs are held, so events are reported on change, not every cycle.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial import cKDTree


# ---- geometry ------------------------------------------------------------------------------
def box_fence(points: np.ndarray, margin: float) -> np.ndarray:
    """Counter-clockwise (in north/east) rectangle ``margin`` metres around ``points`` (K,2)."""
    lo = points.min(axis=0) - margin
    hi = points.max(axis=0) + margin
    return np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]], dtype=float)


def mission_fence(mission: Any, extra_points: np.ndarray | None = None) -> np.ndarray:
    """The mission's fence polygon (K,2): its own, or the box around walls, spawn and targets.

    ``extra_points`` (the vehicles' positions at the start) widen the default box, so vehicles
    placed elsewhere than the mission's spawn disk (SITL, hardware) start inside it.
    """
    s = mission.safety
    if s.geofence is not None:
        return np.asarray(s.geofence, dtype=float)
    pts = [np.asarray(w.start, float) for w in mission.walls] + [np.asarray(w.end, float) for w in mission.walls]
    pts += [np.asarray(t, float) for t in mission.targets.values()]
    sp = mission.swarm.spawn
    radius = sp.radius if sp.radius is not None else 2.5 * np.sqrt(mission.swarm.count)
    c = np.asarray(sp.center, float)
    pts += [c + [radius, radius], c - [radius, radius]]
    allpts = np.vstack(pts)
    if extra_points is not None and len(extra_points):
        finite = np.asarray(extra_points, float)[np.isfinite(extra_points).all(axis=1)]
        allpts = np.vstack([allpts, finite])
    return box_fence(allpts, s.geofence_margin)


def inside_polygon(q: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """(N,) bool: point-in-polygon by ray casting, vectorised over points and edges."""
    x, y = q[:, 0:1], q[:, 1:2]
    a, b = poly, np.roll(poly, -1, axis=0)
    ax, ay, bx, by = a[:, 0], a[:, 1], b[:, 0], b[:, 1]
    straddle = (ay > y) != (by > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        cross_x = ax + (y - ay) * (bx - ax) / (by - ay)
    hits = straddle & (x < cross_x)
    return (hits.sum(axis=1) % 2) == 1


def _outward_normals(poly: np.ndarray) -> np.ndarray:
    """Unit outward normal of each edge, whatever the polygon's winding."""
    a, b = poly, np.roll(poly, -1, axis=0)
    d = b - a
    normals = np.stack([d[:, 1], -d[:, 0]], axis=1)  # right-hand normal
    area2 = np.sum(a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1])
    if area2 < 0:  # clockwise in (x, y): the right-hand normal points inwards
        normals = -normals
    return normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)


def segment_distances(q: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """(N,K) distance from each point to each polygon edge."""
    a, b = poly[None, :, :], np.roll(poly, -1, axis=0)[None, :, :]
    d = b - a
    t = np.clip(np.sum((q[:, None, :] - a) * d, axis=2) / np.maximum(np.sum(d * d, axis=2), 1e-12), 0.0, 1.0)
    closest = a + t[..., None] * d
    return np.linalg.norm(q[:, None, :] - closest, axis=2)


def fence_clamp(q: np.ndarray, v: np.ndarray, poly: np.ndarray, buffer: float) -> tuple[np.ndarray, np.ndarray]:
    """``(v_clamped, inside)``: outward velocity removed within ``buffer`` of an edge.

    Vehicles outside get zero horizontal velocity (held where they are, for the operator).
    """
    inside = inside_polygon(q, poly)
    v = np.array(v, dtype=float, copy=True)
    near = segment_distances(q, poly) < buffer  # (N,K)
    normals = _outward_normals(poly)
    for k in np.flatnonzero(near.any(axis=0)):
        rows = near[:, k] & inside
        out = v[rows] @ normals[k]
        v[rows] -= np.maximum(out, 0.0)[:, None] * normals[k]
    v[~inside] = 0.0
    return v, inside


def closest_approach(q: np.ndarray, v: np.ndarray, pairs: np.ndarray, horizon: float) -> np.ndarray:
    """Minimum distance of each pair (M,2) over ``[0, horizon]`` at constant velocities."""
    return _approach(q, v, pairs, horizon)[0]


def _approach(q: np.ndarray, v: np.ndarray, pairs: np.ndarray, horizon: float) -> tuple[np.ndarray, np.ndarray]:
    """``(dmin, closing)``: closest distance and whether the pair is getting closer now."""
    if len(pairs) == 0:
        return np.zeros(0), np.zeros(0, dtype=bool)
    dq = q[pairs[:, 1]] - q[pairs[:, 0]]
    dv = v[pairs[:, 1]] - v[pairs[:, 0]]
    vv = np.sum(dv * dv, axis=1)
    rate = np.sum(dq * dv, axis=1)
    t = np.clip(-rate / np.maximum(vv, 1e-12), 0.0, horizon)
    return np.linalg.norm(dq + t[:, None] * dv, axis=1), rate < 0.0


def conflict_pairs(q: np.ndarray, v: np.ndarray, *, width: float, horizon: float, mask: np.ndarray | None = None,
                   ) -> tuple[np.ndarray, np.ndarray]:
    """``(pairs (M,2), dmin (M,))`` predicted to come closer than ``width`` within ``horizon``.

    Neighbour search on a k-d tree: only pairs that can meet within the horizon are tested.
    """
    idx = np.arange(len(q)) if mask is None else np.flatnonzero(mask)
    if len(idx) < 2:
        return np.zeros((0, 2), dtype=np.int64), np.zeros(0)
    qs, vs = q[idx], v[idx]
    reach = width + 2.0 * float(np.max(np.linalg.norm(vs, axis=1))) * horizon
    cand = cKDTree(qs).query_pairs(reach, output_type="ndarray")
    if len(cand) == 0:
        return np.zeros((0, 2), dtype=np.int64), np.zeros(0)
    dmin, closing = _approach(qs, vs, cand, horizon)
    # A pair already too close but moving apart is left alone: holding it would keep it close.
    hit = (dmin < width) & closing
    return idx[cand[hit]], dmin[hit]


# ---- the stateful wrapper the ground loop calls -------------------------------------------
@dataclass
class EnvelopeConfig:
    fence: np.ndarray  # (K,2) polygon, mission frame [north, east]
    width: float  # vehicle width: closer centres are a collision
    min_altitude: float
    max_altitude: float
    max_speed: float
    max_accel: float
    horizon_s: float = 0.5
    release_factor: float = 1.25  # a held pair is released when the prediction clears width × this

    @property
    def fence_buffer(self) -> float:
        """Reaction distance: one second at full speed plus the braking distance."""
        return self.max_speed * 1.0 + self.max_speed ** 2 / (2.0 * max(self.max_accel, 1e-6))


@dataclass
class EnvelopeResult:
    v_sp: np.ndarray
    a_ff: np.ndarray
    events: list[dict[str, Any]] = field(default_factory=list)


class SafetyEnvelope:
    def __init__(self, config: EnvelopeConfig, n: int) -> None:
        self.cfg = config
        self.n = n
        self.outside = np.zeros(n, dtype=bool)
        self.fence_clamped = np.zeros(n, dtype=bool)
        self.alt_limited = np.zeros(n, dtype=bool)
        self.held_pairs: set[tuple[int, int]] = set()
        self.counts = {"fence_clamps": 0, "fence_breaches": 0, "altitude_limits": 0, "separation_holds": 0}

    def apply(self, q: np.ndarray, alt: np.ndarray, v_sp: np.ndarray, a_ff: np.ndarray, active: np.ndarray,
              *, dgf: bool) -> EnvelopeResult:
        """Clamp ``v_sp`` (N,3 NED) and ``a_ff``; ``q`` (N,2) and ``alt`` (N,) are predicted states."""
        cfg = self.cfg
        v = np.array(v_sp, dtype=float, copy=True)
        a = np.array(a_ff, dtype=float, copy=True)
        events: list[dict[str, Any]] = []
        finite = np.isfinite(q).all(axis=1) & np.isfinite(alt)
        act = active & finite
        # geofence
        vh, inside = fence_clamp(np.where(finite[:, None], q, 0.0), v[:, :2], cfg.fence, cfg.fence_buffer)
        clamped = act & (np.linalg.norm(vh - v[:, :2], axis=1) > 1e-9) & inside
        v[act, :2] = vh[act]
        a[act & (~inside | clamped), :2] = 0.0
        breach = act & ~inside
        for i in np.flatnonzero(breach & ~self.outside):
            events.append({"kind": "geofence_breach", "uav": int(i), "q": [round(float(c), 2) for c in q[i]],
                           "action": "hold"})
            self.counts["fence_breaches"] += 1
        for i in np.flatnonzero(self.outside & ~breach & act):
            events.append({"kind": "geofence_ok", "uav": int(i)})
        for i in np.flatnonzero(clamped & ~self.fence_clamped):
            events.append({"kind": "geofence_clamp", "uav": int(i)})
            self.counts["fence_clamps"] += 1
        self.outside = breach
        self.fence_clamped = clamped
        # altitude (NED: vz > 0 is down)
        high = act & (alt >= cfg.max_altitude) & (v[:, 2] < 0)
        low = act & (alt <= cfg.min_altitude) & (v[:, 2] > 0) if dgf else np.zeros(self.n, dtype=bool)
        v[high | low, 2] = 0.0
        limited = high | low
        for i in np.flatnonzero(limited & ~self.alt_limited):
            events.append({"kind": "altitude_limit", "uav": int(i), "alt": round(float(alt[i]), 2),
                           "limit": "max" if high[i] else "min"})
            self.counts["altitude_limits"] += 1
        self.alt_limited = limited
        # separation
        qs = np.where(finite[:, None], q, 0.0)
        pairs, dmin = conflict_pairs(qs, v[:, :2], width=cfg.width, horizon=cfg.horizon_s, mask=act)
        new = {(int(i), int(j)) for i, j in pairs}
        keep = set()
        if self.held_pairs:
            held = np.array(sorted(self.held_pairs), dtype=np.int64)
            still = act[held[:, 0]] & act[held[:, 1]]
            # judged on the velocities the vehicles would fly if released
            d_free, closing = _approach(qs, v[:, :2], held, cfg.horizon_s)
            keep = {(int(p[0]), int(p[1])) for p, s, d, c in zip(held.tolist(), still, d_free, closing)
                    if s and c and d < cfg.width * cfg.release_factor}
        dmap = {(int(i), int(j)): float(d) for (i, j), d in zip(pairs, dmin)}
        for p in sorted(new - self.held_pairs):
            events.append({"kind": "separation_hold", "uavs": list(p), "predicted_m": round(dmap[p], 3),
                           "horizon_s": cfg.horizon_s})
            self.counts["separation_holds"] += 1
        for p in sorted(self.held_pairs - new - keep):
            events.append({"kind": "separation_clear", "uavs": list(p)})
        self.held_pairs = new | keep
        if self.held_pairs:
            idx = np.array(sorted({i for p in self.held_pairs for i in p}), dtype=np.int64)
            v[idx, :2] = 0.0
            a[idx, :2] = 0.0
        return EnvelopeResult(v, a, events)

    @property
    def held(self) -> np.ndarray:
        out = np.zeros(self.n, dtype=bool)
        for i, j in self.held_pairs:
            out[i] = out[j] = True
        return out
