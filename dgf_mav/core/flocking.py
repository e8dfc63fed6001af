"""Olfati-Saber (2006) flocking primitives and the α/β/γ control terms, vectorised.

Everything here is a function of arrays. Neighbour pairs come from :func:`neighbour_pairs`:
a dense upper triangle for small swarms (fewer Python-level calls), scipy's cKDTree above
that, so the per-step cost grows near N log N instead of N².
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

DENSE_MAX = 96  # below this many agents the dense triangle is faster than building a tree


@dataclass(frozen=True)
class FlockingParams:
    """Paper parameters. Damping gains follow docs/algorithm.md: cpα = 2√cqα, cpβ = 2√cqβ."""

    d: float = 5.0
    r: float = 6.0
    d_obstacle: float = 1.5
    r_obstacle: float = 1.8
    c_alpha: float = 5.0
    c_beta: float = 12.0
    c_gamma: float = 1.0
    c_gamma_damping: float = 1.0 / 1.8
    epsilon: float = 0.1
    h_alpha: float = 0.2
    h_beta: float = 0.9
    a: float = 5.0
    b: float = 5.0

    @property
    def cp_alpha(self) -> float:
        return 2.0 * math.sqrt(self.c_alpha)

    @property
    def cp_beta(self) -> float:
        return 2.0 * math.sqrt(self.c_beta)

    @property
    def d_alpha(self) -> float:
        return float(sigma_norm_of_distance(self.d, self.epsilon))

    @property
    def r_alpha(self) -> float:
        return float(sigma_norm_of_distance(self.r, self.epsilon))

    @property
    def d_beta(self) -> float:
        return float(sigma_norm_of_distance(self.d_obstacle, self.epsilon))


def sigma_norm_of_distance(dist: np.ndarray | float, eps: float) -> np.ndarray:
    """σ-norm of a vector given its Euclidean length: (√(1+ε‖z‖²) − 1)/ε (smooth at 0)."""
    return (np.sqrt(1.0 + eps * np.square(dist)) - 1.0) / eps


def sigma_norm(z: np.ndarray, eps: float) -> np.ndarray:
    """σ-norm of vectors along the last axis."""
    return sigma_norm_of_distance(np.linalg.norm(z, axis=-1), eps)


def sigma_grad(z: np.ndarray, eps: float) -> np.ndarray:
    """Gradient of the σ-norm, z/√(1+ε‖z‖²): the n_ij direction of the paper's eq. 12."""
    return z / np.sqrt(1.0 + eps * np.sum(z * z, axis=-1, keepdims=True))


def sigma1(z: np.ndarray) -> np.ndarray:
    """σ1(z) = z/√(1+z²) for scalars (elementwise)."""
    return z / np.sqrt(1.0 + z * z)


def sigma1_vec(z: np.ndarray) -> np.ndarray:
    """Vector σ1: z/√(1+‖z‖²), bounded by 1 so distant targets pull with bounded force."""
    return z / np.sqrt(1.0 + np.sum(z * z, axis=-1, keepdims=True))


def bump(z: np.ndarray, h: float) -> np.ndarray:
    """ρh: 1 on [0,h), a cosine ramp to 0 on [h,1), 0 elsewhere; C¹ so forces are smooth."""
    z = np.asarray(z, dtype=float)
    out = np.where((z >= 0) & (z < h), 1.0, 0.0)
    ramp = (z >= h) & (z < 1.0)
    if ramp.any():
        out[ramp] = 0.5 * (1.0 + np.cos(np.pi * (z[ramp] - h) / (1.0 - h)))
    return out


def phi(z: np.ndarray, a: float, b: float) -> np.ndarray:
    """Uneven sigmoid φ(z) = ½[(a+b)σ1(z+c) + (a−b)], c = |a−b|/√(4ab), so φ(0) = 0."""
    c = abs(a - b) / math.sqrt(4.0 * a * b)
    return 0.5 * ((a + b) * sigma1(z + c) + (a - b))


def phi_alpha(z: np.ndarray, params: FlockingParams) -> np.ndarray:
    """Pairwise action φα(z) = ρh(z/rα) φ(z − dα): attracts beyond d, repels inside."""
    return bump(z / params.r_alpha, params.h_alpha) * phi(z - params.d_alpha, params.a, params.b)


def phi_beta(z: np.ndarray, params: FlockingParams) -> np.ndarray:
    """Obstacle action φβ(z) = ρh(z/dβ)(σ1(z − dβ) − 1): repulsive only, zero beyond d'."""
    return bump(z / params.d_beta, params.h_beta) * (sigma1(z - params.d_beta) - 1.0)


_TRIU: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def neighbour_pairs(q: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Index arrays ``(i, j)``, i < j, of all pairs closer than ``radius``."""
    n = len(q)
    if n < 2:
        empty = np.empty(0, dtype=np.intp)
        return empty, empty
    if n <= DENSE_MAX:
        if n not in _TRIU:
            _TRIU[n] = np.triu_indices(n, 1)
        i, j = _TRIU[n]
        diff = q[j] - q[i]
        close = np.einsum("ij,ij->i", diff, diff) < radius * radius
        return i[close], j[close]
    pairs = cKDTree(q).query_pairs(radius, output_type="ndarray")
    return pairs[:, 0], pairs[:, 1]


def alpha_pair_terms(
    q: np.ndarray, p: np.ndarray, i: np.ndarray, j: np.ndarray, params: FlockingParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per pair (i, j), the terms acting on i: full gradient, repulsive-only gradient
    (min(φα, 0), used between groups) and consensus. Terms on j are their negatives."""
    diff = q[j] - q[i]
    dist2 = np.einsum("ij,ij->i", diff, diff)
    root = np.sqrt(1.0 + params.epsilon * dist2)
    z = (root - 1.0) / params.epsilon
    n_ij = diff / root[:, None]
    a_ij = bump(z / params.r_alpha, params.h_alpha)
    action = params.c_alpha * a_ij * phi(z - params.d_alpha, params.a, params.b)
    grad = action[:, None] * n_ij
    rep = np.minimum(action, 0.0)[:, None] * n_ij
    cons = (params.cp_alpha * a_ij)[:, None] * (p[j] - p[i])
    return grad, rep, cons


def row_norm(v: np.ndarray) -> np.ndarray:
    """Euclidean length of each row; einsum avoids np.linalg.norm's per-call overhead."""
    return np.sqrt(np.einsum("ij,ij->i", v, v))


def accumulate(n: int, idx: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """Sum 2-D vectors into ``n`` slots by index (bincount is much faster than np.add.at)."""
    out = np.empty((n, 2))
    out[:, 0] = np.bincount(idx, weights=vectors[:, 0], minlength=n)
    out[:, 1] = np.bincount(idx, weights=vectors[:, 1], minlength=n)
    return out


def u_gamma(q: np.ndarray, p: np.ndarray, target: np.ndarray, params: FlockingParams) -> np.ndarray:
    """Navigation toward γ agents (target velocity 0): −cqγ σ1(q − qr) − cpγ p."""
    return -params.c_gamma * sigma1_vec(q - target) - params.c_gamma_damping * p
