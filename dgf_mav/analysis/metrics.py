"""Flight metrics from positions alone, so ``sim`` and ``fly`` are judged by the same rules.

The accumulator sees one sample per control step (mission-frame positions) and never asks
the controller what it believes: crossings, crashes, collisions and hole occupancy are
recomputed from geometry (docs/algorithm.md, "Metrics"). Counting is by UAV, not by crossing: a
UAV pushed back through a hole is not through until it crosses again.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from dgf_mav.mission import Mission
from dgf_mav.core.obstacles import IN_HOLE_DEPTH
from dgf_mav.mission.scenario import scene_for

WARMUP_S = 10.0  # spawn spacing (2.5 m) is below the lattice spacing; judge after the swarm forms
DENSE_MAX = 96
CLEARANCE_BAND = 2.0  # m either side of a wall in which a UAV's clearance to the solid parts is tracked


def target_radius(mission: Mission, per_target: int) -> float:
    """Target region radius: the paper's 20 m, growing with the UAVs gathered at one target.

    A 5 m α-lattice of k UAVs covers about k·(√3/2)d² m²; twice the radius of that disk, with
    a margin for the cross-group repulsion between neighbouring sub-swarms, is the region.
    """
    d = mission.flocking.d
    lattice_radius = math.sqrt(max(per_target, 1) * (math.sqrt(3) / 2) * d * d / math.pi)
    return max(20.0, 2.0 * lattice_radius + d)


class MetricsAccumulator:
    """Feed :meth:`update` every step, then read :meth:`result`."""

    def __init__(self, mission: Mission, n: int) -> None:
        self.mission = mission
        self.n = n
        self.scene = scene_for(mission)
        self.width = mission.vehicle.width
        self.walls = len(self.scene.walls)
        self.stage = np.zeros(n, dtype=np.int16)  # walls crossed through a hole, in order
        self.last_hole = np.full(n, -1, dtype=np.int16)
        self.through_time = np.full(n, np.nan)
        self._prev_s: np.ndarray | None = None
        self._prev_q: np.ndarray | None = None
        self._touching = np.zeros(n, dtype=bool)
        self.collision_pairs: set[tuple[int, int]] = set()
        self.wall_crashes = 0
        self.crash_events: list[dict[str, Any]] = []
        self.pushed_back = 0
        self.min_pair = math.inf
        self.min_pair_all = math.inf
        self.min_wall_clearance = math.inf  # m, a UAV's edge to the nearest solid piece (near a wall)
        self.max_occupancy = 0
        self.steps = 0
        self.t = 0.0
        self._prev_t = -math.inf
        self.max_speed = 0.0  # m/s, horizontal, any vehicle, any time
        self._last_q = np.zeros((n, 2))
        self._seg_a, self._seg_t, self._seg_len = self.scene.seg_a, self.scene.seg_t, self.scene.seg_len
        self._triu = np.triu_indices(n, 1) if n <= DENSE_MAX else (np.empty(0, int), np.empty(0, int))

    def update(self, t: float, q: np.ndarray, state: Any = None, hole: Any = None, through: Any = None,
               active: np.ndarray | None = None, *, p: np.ndarray | None = None) -> None:
        """One sample. ``state``/``hole``/``through`` are accepted for symmetry and ignored:
        metrics are judged from positions. ``active`` masks vehicles without fresh telemetry
        (their last position still counts for separation). ``p`` are the horizontal
        velocities for the top speed; without them it is the speed between samples."""
        q = np.asarray(q, dtype=float)
        self.steps += 1
        self.t = t
        s = self.scene.signed_distance(q)
        if self._prev_s is not None and ((self._prev_s < 0) != (s < 0)).any():
            self._crossings(t, q, s)
        self._separation(t, q)
        self._wall_contact(q, s)
        if (np.abs(s) < IN_HOLE_DEPTH).any():
            occ = self.scene.in_hole(q, s)
            if (occ >= 0).any():
                self.max_occupancy = max(self.max_occupancy, int(np.bincount(occ[occ >= 0]).max()))
        self._speed(t, q, p)
        self._prev_s = s
        self._prev_q = q.copy()
        self._prev_t = t
        self._last_q = q

    def _speed(self, t: float, q: np.ndarray, p: np.ndarray | None) -> None:
        if p is not None:
            v = np.asarray(p, dtype=float)[:, :2]
        elif self._prev_q is not None and t > self._prev_t:
            v = (q - self._prev_q) / (t - self._prev_t)
        else:
            return
        speed = float(np.sqrt(np.einsum("ij,ij->i", v, v)).max()) if len(v) else 0.0
        if math.isfinite(speed):
            self.max_speed = max(self.max_speed, speed)

    def _crossings(self, t: float, q: np.ndarray, s: np.ndarray) -> None:
        prev, prev_q = self._prev_s, self._prev_q
        for w, wall in enumerate(self.scene.walls):
            fwd = (self.stage == w) & (prev[:, w] < 0) & (s[:, w] >= 0)
            back = (self.stage == w + 1) & (prev[:, w] >= 0) & (s[:, w] < 0)
            for mask, forward in ((fwd, True), (back, False)):
                idx = np.flatnonzero(mask)
                if idx.size == 0:
                    continue
                s0, s1 = prev[idx, w], s[idx, w]
                frac = s0 / np.where(s0 != s1, s0 - s1, 1.0)
                point = prev_q[idx] + frac[:, None] * (q[idx] - prev_q[idx])
                along = (point - wall.start) @ wall.tangent
                hole = self.scene.opening_at(w, along)
                inside = (along >= 0) & (along <= wall.length)
                for k, i in enumerate(idx):
                    if not inside[k]:
                        continue
                    if forward and hole[k] >= 0:
                        self.stage[i] = w + 1
                        self.last_hole[i] = hole[k]
                        if w + 1 == self.walls:
                            self.through_time[i] = t
                    elif forward:
                        self.wall_crashes += 1
                        self.crash_events.append({"t": t, "uav": int(i), "wall": w, "kind": "crossing"})
                        self.stage[i] = w + 1  # it is on the far side now, but never "through"
                        self.last_hole[i] = -1
                        if w + 1 == self.walls:
                            self.through_time[i] = np.nan
                    else:
                        self.stage[i] = w
                        self.pushed_back += 1
                        self.through_time[i] = np.nan

    def _separation(self, t: float, q: np.ndarray) -> None:
        n = self.n
        if n < 2:
            return
        if n <= DENSE_MAX:
            i, j = self._triu
            diff = q[j] - q[i]
            dist2 = np.einsum("ij,ij->i", diff, diff)
            dmin = math.sqrt(float(dist2.min()))
            if dmin < self.width:
                close = dist2 < self.width * self.width
                self.collision_pairs.update(zip(i[close].tolist(), j[close].tolist()))
        else:
            tree = cKDTree(q)
            dd, _ = tree.query(q, k=2)
            dmin = float(dd[:, 1].min())
            if dmin < self.width:
                pairs = tree.query_pairs(self.width, output_type="ndarray")
                self.collision_pairs.update(map(tuple, pairs.tolist()))
        self.min_pair_all = min(self.min_pair_all, dmin)
        if t >= WARMUP_S:
            self.min_pair = min(self.min_pair, dmin)

    def _wall_contact(self, q: np.ndarray, s: np.ndarray) -> None:
        """A UAV whose centre comes within half its width of a solid piece touches the wall.

        Also keeps the closest approach of a UAV's edge to a solid piece while it is within
        ``CLEARANCE_BAND`` of a wall: the margin a flight had at the holes, which shows a near
        miss long before a run turns into a contact."""
        half = self.width / 2
        near = np.flatnonzero((np.abs(s) < max(half, CLEARANCE_BAND)).any(axis=1))
        touching = np.zeros(self.n, dtype=bool)
        if near.size and len(self._seg_len):
            rel = q[near][:, None, :] - self._seg_a[None]
            tt = np.clip(np.einsum("kmd,md->km", rel, self._seg_t), 0, self._seg_len[None])
            proj = self._seg_a[None] + tt[..., None] * self._seg_t[None]
            dist = np.linalg.norm(proj - q[near][:, None, :], axis=2).min(axis=1)
            touching[near[dist < half]] = True
            self.min_wall_clearance = min(self.min_wall_clearance, float(dist.min()) - half)
        onset = touching & ~self._touching
        if onset.any():
            self.wall_crashes += int(onset.sum())
            self.crash_events.extend({"t": self.t, "uav": int(i), "kind": "contact"} for i in np.flatnonzero(onset))
        self._touching = touching

    def in_target(self) -> np.ndarray:
        """Per vehicle: through a hole of the last wall and, at its last sample, inside the
        target region of that hole (radius growing with how many went through it)."""
        passed_ok = (self.stage >= self.walls) & (self.last_hole >= 0)
        in_target = np.zeros(self.n, dtype=bool)
        for h in self.scene.walls[-1].holes:
            sel = passed_ok & (self.last_hole == h)
            if sel.any():
                radius = target_radius(self.mission, int(sel.sum()))
                in_target[sel] = np.linalg.norm(self._last_q[sel] - self.scene.targets[h], axis=1) <= radius
        return in_target

    def result(self, **extra: Any) -> dict[str, Any]:
        through = self.stage >= self.walls
        passed_ok = through & (self.last_hole >= 0)
        names = self.scene.hole_names
        final_holes = [h for h in self.scene.walls[-1].holes]
        per_hole = {names[h]: int(np.count_nonzero(passed_ok & (self.last_hole == h))) for h in final_holes}
        in_target = self.in_target()
        passed = int(passed_ok.sum())
        all_through = passed == self.n
        passage = round(float(np.nanmax(self.through_time)), 4) if all_through and self.n else None
        success = bool(
            all_through and in_target.all() and not self.collision_pairs and self.wall_crashes == 0
            and self.max_occupancy <= 1
        )
        out: dict[str, Any] = {
            "success": success,
            "n": self.n,
            "passed": passed,
            "passage_time_s": passage,
            "min_pair_distance_m": None if math.isinf(self.min_pair) else round(self.min_pair, 4),
            "min_pair_distance_all_m": None if math.isinf(self.min_pair_all) else round(self.min_pair_all, 4),
            "min_wall_clearance_m": None if math.isinf(self.min_wall_clearance)
            else round(self.min_wall_clearance, 4),
            "collisions": len(self.collision_pairs),
            "wall_crashes": self.wall_crashes,
            "max_hole_occupancy": self.max_occupancy,
            "per_hole": per_hole,
            "in_target": int(in_target.sum()),
            "pushed_back": self.pushed_back,
            "sim_time_s": round(self.t, 4),
            "steps": self.steps,
            "max_speed_ms": round(self.max_speed, 3) if self.steps else None,
        }
        out.update(extra)
        return out
