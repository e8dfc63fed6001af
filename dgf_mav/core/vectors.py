"""Row-wise vector helpers shared by the core, the simulator and the ground controller's guidance."""
from __future__ import annotations

import numpy as np

__all__ = ["clamp_norm", "within_limit"]


def clamp_norm(v: np.ndarray, limit: float | np.ndarray) -> np.ndarray:
    """Scale rows of ``v`` down to at most ``limit`` in length (one limit, or one per row),
    direction kept.

    The early return matters: in most steps nothing exceeds the limit and the copy is skipped."""
    v = np.asarray(v, dtype=float)
    norm2 = np.einsum("ij,ij->i", v, v)
    if (norm2 <= limit * limit).all():
        return v
    scale = np.minimum(1.0, limit / np.sqrt(np.maximum(norm2, 1e-24)))
    return v * scale[:, None]


def within_limit(first: np.ndarray, rest: np.ndarray, limit: float) -> np.ndarray:
    """``first + λ·rest`` per row with the largest λ in [0, 1] that keeps the row within
    ``limit`` (``first`` alone scaled down to it if even that is too long).

    Why: the vehicle scales its whole acceleration down to its limit, which also scales a
    safety correction added on top of the flocking terms; giving up flocking first keeps the
    correction whole."""
    if not np.isfinite(limit):
        return first + rest
    total = first + rest
    over = np.einsum("ij,ij->i", total, total) > limit * limit
    if not over.any():
        return total
    c, r = first[over], rest[over]
    rr = np.einsum("ij,ij->i", r, r)
    cr = np.einsum("ij,ij->i", c, r)
    cc = np.einsum("ij,ij->i", c, c)
    disc = np.maximum(cr * cr - rr * (cc - limit * limit), 0.0)
    lam = np.clip((-cr + np.sqrt(disc)) / np.maximum(rr, 1e-12), 0.0, 1.0)
    fixed = c + lam[:, None] * r
    out = total.copy()
    out[over] = clamp_norm(fixed, limit)
    return out
