"""When a run is over, and which crashes go into its record: one rule for ``sim`` and ``fly``.

A run ends ``settle_s`` after every vehicle still in the game is through the last wall (they
only hover after that), when no vehicle is left in the game, or at the mission's duration.
Why the settle time: a vehicle just through a hole can still be pushed back by the others'
repulsion, and the metrics count it only once it stays through.

Given which vehicles are in their target region (``gathered``), it also waits, at most
``gather_s`` longer, until every one still in the game is: the last UAVs through a hole of a
large swarm, or vehicles slowed by a lossy link, can need more than ``settle_s`` to reach the
region, and ending the run under them judges a sound flight a failure.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["SettleRule", "crash_record_events"]


class SettleRule:
    def __init__(self, settle_s: float, gather_s: float = 20.0) -> None:
        self.settle_s = settle_s
        self.gather_s = gather_s
        self._done_since: float | None = None

    def update(self, t: float, through: np.ndarray, active: np.ndarray | None = None,
               duration_s: float | None = None, gathered: Callable[[], np.ndarray] | None = None) -> str | None:
        """The reason the run ends at ``t`` (``"all through"``, ``"no active vehicles"``,
        ``"duration"``), or ``None`` while it goes on. ``gathered`` is asked only once every
        vehicle has been through for ``settle_s``."""
        active = np.ones(len(through), dtype=bool) if active is None else active
        if not active.any():
            return "no active vehicles"
        if (through | ~active).all():
            self._done_since = t if self._done_since is None else self._done_since
            waited = t - self._done_since
            if waited >= self.settle_s:
                if gathered is None or waited >= self.settle_s + self.gather_s or (gathered() | ~active).all():
                    return "all through"
        else:
            self._done_since = None
        if duration_s is not None and t >= duration_s:
            return "duration"
        return None


def crash_record_events(metrics: Any) -> list[tuple[str, dict[str, Any]]]:
    """The accumulator's wall events as record events: ``wall_contact`` (touching a wall
    outside a hole) and ``wall_crash`` (crossing a wall outside a hole), each with its ``t``."""
    out = []
    for ev in metrics.crash_events:
        kind = "wall_contact" if ev["kind"] == "contact" else "wall_crash"
        out.append((kind, {k: v for k, v in ev.items() if k != "kind"}))
    return out
