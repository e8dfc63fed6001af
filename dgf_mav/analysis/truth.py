"""Score a SITL flight on the simulator's truth, beside the score on the autopilots' estimates.

The flight's own metrics judge what the controller saw: the EKF positions, which on SITL
wander by metres, so two vehicles can touch while their estimates are 3 m apart (or the
reverse). Where every vehicle streams its true state (:mod:`dgf_mav.link.truth`) a second
:class:`~dgf_mav.analysis.metrics.MetricsAccumulator` sees the true positions at the same
control steps, by the same rules, and the flight's ``success`` is judged on it: a collision
is a collision. ``metrics.json`` keeps both: the top level as before (estimates) with
``success_estimate``, and a ``truth`` section with the same keys; ``judged_on`` says which.

The truth is extrapolated to the control step with its own velocity over its age (at most
``MAX_AGE_S``): truth at 20 Hz against a 20 Hz loop is up to a step old, and 5 m/s times
50 ms is 0.25 m of separation error that would otherwise be scored.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from dgf_mav.analysis.metrics import MetricsAccumulator
from dgf_mav.link.truth import TruthTable
from dgf_mav.record.truth import TruthWriter

__all__ = ["TRUTH_KEYS", "TruthScorer"]

MAX_AGE_S = 0.5
TRUTH_KEYS = ("success", "passed", "passage_time_s", "min_pair_distance_m", "min_pair_distance_all_m", "collisions",
              "wall_crashes", "max_hole_occupancy", "per_hole", "in_target", "pushed_back", "max_speed_ms", "steps")


class TruthScorer:
    """Feed :meth:`update` at every scored control step; :meth:`apply` merges into the result."""

    def __init__(self, mission: Any, n: int, table: TruthTable, out_dir: str | Path | None = None) -> None:
        self.table = table
        self.metrics = MetricsAccumulator(mission, n)
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self.writer: TruthWriter | None = None
        self.missing_steps = 0  # scored steps at which some vehicle had no truth yet
        self.max_age = 0.0

    def update(self, t: float, now: float) -> None:
        table = self.table
        if not table.samples.any():
            return  # not a SITL flight (or not yet): nothing to write, nothing to score
        age = now - table.arrival_t
        ned = table.ned + table.vel * np.clip(age, 0.0, MAX_AGE_S)[:, None]
        if self.writer is None and self.out_dir is not None:
            self.writer = TruthWriter(self.out_dir, table.n)
        if self.writer is not None:
            self.writer.append(t, ned, table.vel, np.where(np.isfinite(age), age, np.nan))
        if not table.available:
            self.missing_steps += 1
            return
        self.max_age = max(self.max_age, float(age.max()))
        self.metrics.update(t, ned[:, :2], p=table.vel[:, :2])

    @property
    def scored(self) -> bool:
        """Truth covered every vehicle at every scored step."""
        return self.metrics.steps > 0 and self.missing_steps == 0

    def apply(self, result: dict[str, Any]) -> dict[str, Any]:
        """Add the ``truth`` section and judge ``success`` on it when it covers the flight.
        Call before any override of ``success`` (abort, error), which must still win."""
        result["success_estimate"] = result.get("success")
        if self.metrics.steps == 0:
            result["truth"] = None
            result["judged_on"] = "estimate"
            return result
        scored = self.metrics.result()
        truth = {k: scored[k] for k in TRUTH_KEYS}
        truth["missing_steps"] = self.missing_steps
        truth["max_age_s"] = round(self.max_age, 3)
        result["truth"] = truth
        if self.scored:
            result["success"] = truth["success"]
            result["judged_on"] = "truth"
        else:
            result["judged_on"] = "estimate"
        return result

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
