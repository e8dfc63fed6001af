"""Where each UAV crossed each wall's plane, by estimate and by simulator truth: its offset from
the hole's axis, its sideways speed there and the margin left to the hole's edge.

Why it is its own figure: a passer that reaches the plane off the axis and still drifting is
the wall contact waiting for a worse run; metrics.json only says whether one happened.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from dgf_mav.mission import load_mission
from dgf_mav.record import read_record

__all__ = ["crossing_table"]


def _crossings(t: np.ndarray, q: np.ndarray, p: np.ndarray | None, start: np.ndarray, normal: np.ndarray):
    """(index, fraction) of each UAV's first crossing of the wall line, per UAV (or None)."""
    s = (q - start) @ normal  # (T, N)
    out = []
    for i in range(q.shape[1]):
        k = np.flatnonzero((s[:-1, i] < 0) != (s[1:, i] < 0))
        if k.size == 0:
            out.append(None)
            continue
        k0 = int(k[0])
        f = s[k0, i] / (s[k0, i] - s[k0 + 1, i])
        out.append((k0, float(f)))
    return out


def crossing_table(record: Path) -> list[dict]:
    rec = read_record(record)
    mission = load_mission(record / "mission.yaml")
    half_vehicle = mission.vehicle.width / 2
    rows = []
    S, T = rec.samples, rec.truth
    for w, wall in enumerate(mission.walls):
        a, b = np.asarray(wall.start, float), np.asarray(wall.end, float)
        tangent = (b - a) / np.linalg.norm(b - a)
        normal = np.array([-tangent[1], tangent[0]])
        centres = np.array([h.center for h in wall.holes], float)
        est = _crossings(S["t"], S["q"], S["p"], a, normal)
        tru = _crossings(T["t"], T["q"], None, a, normal) if T is not None and len(T["t"]) else [None] * len(est)
        for i, hit in enumerate(est):
            if hit is None:
                continue
            k, f = hit
            q = S["q"][k, i] + f * (S["q"][k + 1, i] - S["q"][k, i])
            h = int(np.argmin(np.abs((centres - q) @ tangent)))
            hole = wall.holes[h]
            off = float((q - centres[h]) @ tangent)
            side = float(S["p"][k, i] @ tangent)
            row = {"wall": w, "uav": i, "hole": hole.name, "t": float(S["t"][k]), "est_offset": off,
                   "side_speed": side, "est_margin": hole.width / 2 - half_vehicle - abs(off)}
            if tru[i] is not None:
                kt, ft = tru[i]
                qt = T["q"][kt, i] + ft * (T["q"][kt + 1, i] - T["q"][kt, i])
                row["truth_offset"] = float((qt - centres[h]) @ tangent)
                row["truth_margin"] = hole.width / 2 - half_vehicle - abs(row["truth_offset"])
            rows.append(row)
    return rows
