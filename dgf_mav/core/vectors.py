"""Row-wise vector helpers shared by the core, the simulator and the ground controller's guidance."""
from __future__ import annotations

import numpy as np

__all__ = ["clamp_norm"]


def clamp_norm(v: np.ndarray, limit: float) -> np.ndarray:
    """Scale rows of ``v`` down to at most ``limit`` in length, direction kept.

    The early return matters: in most steps nothing exceeds the limit and the copy is skipped."""
    v = np.asarray(v, dtype=float)
    norm2 = np.einsum("ij,ij->i", v, v)
    if norm2.max(initial=0.0) <= limit * limit:
        return v
    scale = np.minimum(1.0, limit / np.sqrt(np.maximum(norm2, 1e-24)))
    return v * scale[:, None]
