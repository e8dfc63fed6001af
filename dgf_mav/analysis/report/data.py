"""What the figures need from a record, computed once and decimated for plotting.

A record holds one row per control step (20 Hz): an hour of flight is 72 000 rows, and a few
hundred vehicles make per-vehicle lines unreadable and slow to draw anyway. Everything here is
cut to at most ``max_points`` instants before any figure touches it; pair distances use a
k-d tree per instant so hundreds of vehicles stay cheap.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from dgf_mav.record import Record

STATE_NAMES = ("flock", "S1", "S2", "S3 pass", "S4 wait")
DELTA = 0.6  # the paper's elastic quasi-lattice slack δ: distances stay above d - δ


@dataclass(frozen=True)
class View:
    """A decimated, plot-ready view of one record."""

    record: Record
    idx: np.ndarray  # the row indices kept
    t: np.ndarray
    q: np.ndarray  # (T', N, 2)
    p: np.ndarray
    state: np.ndarray
    hole: np.ndarray
    final_hole: np.ndarray  # (N,) last assigned hole, -1 never assigned: the UAV's sub-swarm

    @property
    def n(self) -> int:
        return int(self.q.shape[1])

    @property
    def mission(self) -> Any:
        return self.record.mission

    @property
    def hole_names(self) -> list[str]:
        return self.record.hole_names or [h.name for h in self.mission.holes]


def decimate(rows: int, max_points: int) -> np.ndarray:
    """Evenly spaced row indices that always include the first and the last row."""
    if rows <= max_points:
        return np.arange(rows)
    return np.unique(np.linspace(0, rows - 1, max_points).round().astype(np.int64))


def make_view(record: Record, *, max_points: int = 1500) -> View:
    rows = len(record.samples)
    idx = decimate(rows, max_points)
    hole_all = np.asarray(record.hole)
    final = np.full(record.n, -1, dtype=np.int64)
    if rows:
        assigned = hole_all >= 0
        # last row in which each UAV had a hole; -1 if never
        last_row = np.where(assigned.any(axis=0), rows - 1 - np.argmax(assigned[::-1], axis=0), -1)
        has = last_row >= 0
        final[has] = hole_all[last_row[has], np.nonzero(has)[0]]
    return View(record=record, idx=idx, t=np.asarray(record.t)[idx], q=np.asarray(record.q, dtype=np.float64)[idx],
                p=np.asarray(record.p, dtype=np.float64)[idx], state=np.asarray(record.state)[idx],
                hole=hole_all[idx], final_hole=final)


def nearest_distances(q: np.ndarray) -> np.ndarray:
    """(T, N) distance from each UAV to its nearest neighbour; NaN where a position is unknown."""
    out = np.full(q.shape[:2], np.nan)
    if q.shape[1] < 2:
        return out
    for k in range(q.shape[0]):
        ok = np.isfinite(q[k]).all(axis=1)
        if ok.sum() < 2:
            continue
        dist, _ = cKDTree(q[k, ok]).query(q[k, ok], k=2)
        out[k, ok] = dist[:, 1]
    return out


def distances_from(q: np.ndarray, uav: int) -> np.ndarray:
    """(T, N) distance from one UAV to every UAV (its own column is NaN)."""
    d = np.linalg.norm(q - q[:, uav : uav + 1, :], axis=2)
    d[:, uav] = np.nan
    return d


def speed_limits(values: np.ndarray) -> tuple[float, float]:
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return (-1.0, 1.0)
    lo, hi = float(finite.min()), float(finite.max())
    pad = 0.05 * max(hi - lo, 1e-3)
    return lo - pad, hi + pad


def headline(record: Record) -> str:
    """The figure title: which mission, which algorithm, and whether it worked."""
    m = record.metrics or {}
    mission = record.mission
    algo = m.get("algo")
    n = m.get("n", record.n)
    parts = [f"{mission.name}" + (f" [{algo}]" if algo else "") + f"  N={n}"]
    if record.metrics is None:
        parts.append(f"PARTIAL record ({len(record.samples)} rows, no metrics.json)")
    else:
        parts.append("SUCCESS" if m.get("success") else "FAILED")
        passed = m.get("passed")
        if passed is not None:
            parts.append(f"through {passed}/{n}")
        passage = m.get("passage_time_s")
        if isinstance(passage, (int, float)) and math.isfinite(passage):
            parts.append(f"passage {passage:.1f} s")
        mpd = m.get("min_pair_distance_m")
        if isinstance(mpd, (int, float)):
            parts.append(f"min sep {mpd:.2f} m")
        parts.append(f"collisions {m.get('collisions', '?')}  wall crashes {m.get('wall_crashes', '?')}")
    return "  ·  ".join(parts)
