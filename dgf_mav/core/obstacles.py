"""Walls with holes: β-agent projections, wall-plane crossings and hole membership.

A wall is a segment; its holes cut it into solid pieces. Every UAV is projected onto every
solid piece, clamped to the piece, so each hole edge acts as a point obstacle (docs/algorithm.md).
Walls may have any orientation and any number of holes; several walls are crossed in the
order given. Each wall's normal points to the side of its holes' targets ("forward").
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dgf_mav.core.flocking import FlockingParams, bump, phi_beta, sigma_norm_of_distance

IN_HOLE_DEPTH = 1.0  # a UAV within this of the wall plane, inside an opening, is "in" the hole


@dataclass(frozen=True)
class Hole:
    name: str
    center: np.ndarray
    width: float
    wall: int
    along: float  # position of the centre along its wall, metres from the wall's start


@dataclass(frozen=True)
class Wall:
    start: np.ndarray
    end: np.ndarray
    tangent: np.ndarray
    normal: np.ndarray  # unit, pointing toward this wall's targets
    length: float
    holes: tuple[int, ...]  # indices into Scene.holes


@dataclass(frozen=True)
class Scene:
    """Static geometry of a mission, precomputed for fast per-step queries."""

    walls: tuple[Wall, ...]
    holes: tuple[Hole, ...]
    targets: np.ndarray  # (H, 2), target of each hole, same order as holes
    seg_a: np.ndarray = field(repr=False)  # (M, 2) solid pieces
    seg_t: np.ndarray = field(repr=False)  # (M, 2) unit tangents
    seg_len: np.ndarray = field(repr=False)  # (M,)
    seg_wall: np.ndarray = field(repr=False)  # (M,) wall index of each piece
    hole_lo: np.ndarray = field(repr=False)  # (H,) opening start along its wall
    hole_hi: np.ndarray = field(repr=False)
    wall_start: np.ndarray = field(repr=False)  # (W, 2)
    wall_normal: np.ndarray = field(repr=False)  # (W, 2)
    wall_tangent: np.ndarray = field(repr=False)  # (W, 2)

    @classmethod
    def build(
        cls,
        walls: list[tuple[tuple[float, float], tuple[float, float], list[tuple[str, tuple[float, float], float]]]],
        targets: dict[str, tuple[float, float]],
    ) -> "Scene":
        """From ``[(start, end, [(hole name, centre, width), ...]), ...]`` and targets by name."""
        wall_objs: list[Wall] = []
        hole_objs: list[Hole] = []
        seg_a, seg_t, seg_len, seg_wall = [], [], [], []
        for w, (start, end, holes) in enumerate(walls):
            a, b = np.asarray(start, float), np.asarray(end, float)
            length = float(np.linalg.norm(b - a))
            tangent = (b - a) / length
            normal = np.array([-tangent[1], tangent[0]])
            side = np.mean([(np.asarray(targets[name], float) - a) @ normal for name, _, _ in holes])
            if side < 0:
                normal = -normal
            indices = []
            spans = []
            for name, center, width in holes:
                c = np.asarray(center, float)
                along = float((c - a) @ tangent)
                indices.append(len(hole_objs))
                hole_objs.append(Hole(name=name, center=c, width=float(width), wall=w, along=along))
                spans.append((along - width / 2, along + width / 2))
            cursor = 0.0
            for lo, hi in sorted(spans) + [(length, length)]:
                if lo > cursor + 1e-9:
                    seg_a.append(a + cursor * tangent)
                    seg_t.append(tangent)
                    seg_len.append(lo - cursor)
                    seg_wall.append(w)
                cursor = max(cursor, hi)
            wall_objs.append(Wall(start=a, end=b, tangent=tangent, normal=normal, length=length,
                                  holes=tuple(indices)))
        return cls(
            walls=tuple(wall_objs),
            holes=tuple(hole_objs),
            targets=np.array([targets[h.name] for h in hole_objs], dtype=float),
            seg_a=np.array(seg_a, dtype=float).reshape(-1, 2),
            seg_t=np.array(seg_t, dtype=float).reshape(-1, 2),
            seg_len=np.array(seg_len, dtype=float),
            seg_wall=np.array(seg_wall, dtype=np.intp),
            hole_lo=np.array([h.along - h.width / 2 for h in hole_objs]),
            hole_hi=np.array([h.along + h.width / 2 for h in hole_objs]),
            wall_start=np.array([w.start for w in wall_objs]),
            wall_normal=np.array([w.normal for w in wall_objs]),
            wall_tangent=np.array([w.tangent for w in wall_objs]),
        )

    @property
    def hole_names(self) -> list[str]:
        return [h.name for h in self.holes]

    def signed_distance(self, q: np.ndarray) -> np.ndarray:
        """(N, W) distance to each wall's line, positive on the forward (target) side."""
        return q @ self.wall_normal.T - np.einsum("wk,wk->w", self.wall_start, self.wall_normal)

    def along(self, q: np.ndarray) -> np.ndarray:
        """(N, W) coordinate along each wall from its start."""
        return q @ self.wall_tangent.T - np.einsum("wk,wk->w", self.wall_start, self.wall_tangent)

    def opening_at(self, wall: int, along: np.ndarray) -> np.ndarray:
        """Hole index whose opening contains each ``along`` coordinate on ``wall``, else -1."""
        out = np.full(along.shape, -1, dtype=np.int16)
        for h in self.walls[wall].holes:
            out[(along >= self.hole_lo[h]) & (along <= self.hole_hi[h])] = h
        return out

    def in_hole(self, q: np.ndarray, s: np.ndarray | None = None) -> np.ndarray:
        """(N,) index of the hole each UAV is inside (within 1 m of the plane), else -1."""
        s = self.signed_distance(q) if s is None else s
        out = np.full(len(q), -1, dtype=np.int16)
        for w in range(len(self.walls)):
            near = np.flatnonzero(np.abs(s[:, w]) < IN_HOLE_DEPTH)
            if near.size:
                wall = self.walls[w]
                hole = self.opening_at(w, (q[near] - wall.start) @ wall.tangent)
                out[near[hole >= 0]] = hole[hole >= 0]
        return out

    def beta_terms(self, q: np.ndarray, p: np.ndarray, params: FlockingParams,
                   s: np.ndarray | None = None) -> np.ndarray:
        """uβ for every UAV: repulsion from, and velocity matching with, the nearest wall points.

        Only UAVs within r' of some wall line can feel a piece, so the projection work is done
        for those alone: the cost stays O(N) with a tiny constant for large swarms.
        """
        n = len(q)
        u = np.zeros((n, 2))
        if len(self.seg_len) == 0 or n == 0:
            return u
        s = self.signed_distance(q) if s is None else s
        near = np.flatnonzero((np.abs(s) < params.r_obstacle).any(axis=1))
        if near.size == 0:
            return u
        qn, pn = q[near], p[near]
        rel = qn[:, None, :] - self.seg_a[None]  # (k, M, 2)
        t_raw = np.einsum("kmd,md->km", rel, self.seg_t)
        t = np.clip(t_raw, 0.0, self.seg_len[None])
        proj = self.seg_a[None] + t[..., None] * self.seg_t[None]
        diff = proj - qn[:, None, :]
        dist = np.sqrt(np.einsum("kmd,kmd->km", diff, diff))
        active = dist < params.r_obstacle
        if not active.any():
            return u
        z = sigma_norm_of_distance(dist, params.epsilon)
        n_hat = diff / np.sqrt(1.0 + params.epsilon * dist * dist)[..., None]
        grad = (params.c_beta * phi_beta(z, params) * active)[..., None] * n_hat
        interior = (t_raw > 0.0) & (t_raw < self.seg_len[None])
        p_hat = np.where(interior[..., None], np.einsum("kd,md->km", pn, self.seg_t)[..., None] * self.seg_t[None], 0.0)
        b = bump(z / params.d_beta, params.h_beta) * active
        cons = (params.cp_beta * b)[..., None] * (p_hat - pn[:, None, :])
        u[near] = (grad + cons).sum(axis=1)
        return u

    def wall_barrier(self, q: np.ndarray, p: np.ndarray, u: np.ndarray, dt: float, *, keep_out: float,
                     zone: float, tau: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
        """Limit each UAV's approach speed toward solid wall parts so it never closes within
        ``keep_out`` of them: approach speed after the step ≤ (distance − keep_out)/tau.

        The β term is a bounded spring: a large crowd pressing from behind (seen at N=100)
        can push the front UAVs through it. This filter is the hard floor under it, a
        discrete control-barrier condition on the velocity the step will produce; it only
        acts within ``zone`` of a wall and only removes the component toward the wall.
        Returns the filtered ``u`` and a mask of the UAVs it changed.
        """
        changed = np.zeros(len(q), dtype=bool)
        if len(self.seg_len) == 0 or len(q) == 0:
            return u, changed
        s = self.signed_distance(q)
        near = np.flatnonzero((np.abs(s) < zone).any(axis=1))
        if near.size == 0:
            return u, changed
        u = u.copy()
        qn = q[near]
        rel = qn[:, None, :] - self.seg_a[None]
        t = np.clip(np.einsum("kmd,md->km", rel, self.seg_t), 0.0, self.seg_len[None])
        proj = self.seg_a[None] + t[..., None] * self.seg_t[None]
        diff = proj - qn[:, None, :]
        dist = np.sqrt(np.einsum("kmd,kmd->km", diff, diff))
        for m in range(len(self.seg_len)):
            rows = np.flatnonzero(dist[:, m] < zone)
            if rows.size == 0:
                continue
            idx = near[rows]
            toward = diff[rows, m] / np.maximum(dist[rows, m], 1e-9)[:, None]
            v_next = p[idx] + u[idx] * dt
            approach = np.einsum("kd,kd->k", toward, v_next)
            allowed = np.maximum(dist[rows, m] - keep_out, 0.0) / tau
            excess = approach - allowed
            hit = excess > 0
            if hit.any():
                u[idx[hit]] -= toward[hit] * (excess[hit] / dt)[:, None]
                changed[idx[hit]] = True
        return u, changed
