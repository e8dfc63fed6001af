"""What observers and the terminal see of the swarm: a JSON-ready snapshot (≤ 10 Hz to MQTT and
the web view) and the status-line dict. Built from arrays the loop already has, no I/O."""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from dgf_mav.core import MotionState, StepOutput

__all__ = ["STATE_LABELS", "per_hole_passed", "state_counts", "status_dict", "swarm_snapshot"]

STATE_LABELS = tuple(s.name.lower() if s is MotionState.FLOCK else s.name for s in MotionState)


def state_counts(out: StepOutput) -> dict[str, int]:
    counts = np.bincount(out.state.astype(np.int64), minlength=len(STATE_LABELS))
    return {STATE_LABELS[k]: int(counts[k]) for k in range(len(STATE_LABELS))}


def per_hole_passed(out: StepOutput, hole_names: Sequence[str]) -> dict[str, int]:
    return {name: int(np.count_nonzero(out.through & (out.hole == h))) for h, name in enumerate(hole_names)}


def swarm_snapshot(*, t: float, phase: str, paused: bool, ned: np.ndarray, vel: np.ndarray, fresh: np.ndarray,
                   excluded: np.ndarray, out: StepOutput | None, hole_names: Sequence[str],
                   ages: np.ndarray | None = None, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    n = len(ned)
    vehicles = []
    for i in range(n):
        v: dict[str, Any] = {
            "id": i, "q": [round(float(ned[i, 0]), 3), round(float(ned[i, 1]), 3)],
            "alt": round(float(-ned[i, 2]), 3), "p": [round(float(vel[i, 0]), 3), round(float(vel[i, 1]), 3)],
            "state": int(out.state[i]) if out is not None else 0,
            "hole": hole_names[out.hole[i]] if out is not None and out.hole[i] >= 0 else None,
            "passed": bool(out.through[i]) if out is not None else False,
            "active": bool(not excluded[i] and fresh[i]),
            "excluded": bool(excluded[i]),
        }
        if ages is not None and np.isfinite(ages[i]):
            v["age_ms"] = round(float(ages[i]) * 1e3, 1)
        vehicles.append(v)
    snap = {"t": round(t, 3), "phase": phase, "paused": paused, "n": n, "vehicles": vehicles,
            "holes": list(hole_names)}
    if extra:
        snap.update(extra)
    return snap


def status_dict(*, phase: str, paused: bool, n: int, t: float, out: StepOutput | None, hole_names: Sequence[str],
                excluded: int, loop: dict[str, Any] | None) -> dict[str, Any]:
    d: dict[str, Any] = {"phase": phase + (" (paused)" if paused else ""), "n": n, "t": t}
    if out is not None:
        d["states"] = state_counts(out)
        d["per_hole"] = per_hole_passed(out, hole_names)
        d["passed"] = int(out.through.sum())
    d["excluded"] = excluded
    if loop is not None:
        d["loop"] = loop
    return d
