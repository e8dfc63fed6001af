"""What the flight does with each step of the game: metrics, truth, record, events, the end.

Kept apart from the loop because it is the judge, not the pilot: it reads the controller's
output and the measured states, never changes a setpoint, and decides when the DGF phase is
over (every UAV through and settled, the mission's duration, or a crossing through solid wall,
which ends the game under its own name).
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from dgf_mav.core import StepOutput

if TYPE_CHECKING:
    from dgf_mav.flight.flight import Flight

__all__ = ["after_game_step"]


def after_game_step(f: Flight, t: float, ned: np.ndarray, vel: np.ndarray, out: StepOutput,
                    active: np.ndarray) -> None:
    """Record, judge and decide the end of the DGF phase from the controller's output."""
    f._mission_t = t
    f._out = out
    q_meas = ned[:, :2]
    f.metrics.update(t, q_meas, out.state, out.hole, out.through, p=vel[:, :2])
    f.truth_scorer.update(t, f.clock.now())
    if f.record is not None:
        f.record.append(t, q_meas, vel[:, :2], -ned[:, 2], out.state, out.hole, out.through,
                        out.u_alpha, out.u_beta, out.u_gamma)
    for ev in out.events:
        ev = dict(ev)
        kind = ev.pop("kind")
        f.event(kind, t=ev.pop("t", t), **ev)
    # The core's "through" is what it believes; a vehicle that crossed the wall plane through
    # solid wall is past the wall but not through a hole, so the end and its reason follow
    # the metrics' crossing judgement (positions against the openings).
    m = f.metrics
    why = f.settle.update(t, out.through & (m.stage >= m.walls), active, f.mission.control.duration_s,
                          gathered=m.in_target)
    if why == "all through" and (m.last_hole[active] < 0).any():
        why = f"all past the wall, {int((m.last_hole[active] < 0).sum())} through solid wall"
    if why is not None and not f._dgf_done.is_set():
        f.event("dgf_end", reason=why)
        f._dgf_done.set()
