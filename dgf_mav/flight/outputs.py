"""What a flight shows while it flies: the status line (a few times a second) and the observers'
state snapshots (``state_rate_hz``), both throttled in wall time so that a 50 Hz loop does not
flood a terminal or a broker."""
from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np

from dgf_mav.flight.snapshot import status_dict, swarm_snapshot

if TYPE_CHECKING:
    from dgf_mav.flight.flight import Flight

__all__ = ["Outputs"]


class Outputs:
    def __init__(self, flight: "Flight") -> None:
        self.f = flight
        self._next_state = 0.0
        self._next_status = 0.0

    def publish(self, ned: np.ndarray, vel: np.ndarray, fresh: np.ndarray, ages: np.ndarray) -> None:
        f = self.f
        wall = time.monotonic()
        if wall >= self._next_status:
            self.status_update(self.status(), force=True)
        if f.events.observer is None or wall < self._next_state:
            return
        self._next_state = wall + 1.0 / f.opt.state_rate_hz
        f.events.state(swarm_snapshot(
            t=f.mission_t, phase=f.phase, paused=f.paused, ned=ned, vel=vel, fresh=fresh,
            excluded=f.roster.excluded, out=f._out, hole_names=f.controller.hole_names, ages=ages))

    def status(self) -> dict[str, Any]:
        f = self.f
        loop = ({"rate_hz": 1.0 / f.mission.control.dt, "overruns": f.stats.overruns, **f.stats.recent()}
                if f.stats.cycles else None)
        return status_dict(phase=f.phase, paused=f.paused, n=f.n, t=f.mission_t, out=f._out,
                           hole_names=f.controller.hole_names, excluded=int(f.roster.excluded.sum()), loop=loop)

    def ready_progress(self, ready: int, n: int) -> None:
        self.status_update({"phase": "ready", "ready": ready, "n": n}, force=False)

    def status_update(self, status: dict[str, Any], *, force: bool) -> None:
        wall = time.monotonic()
        if force or wall >= self._next_status:
            self._next_status = wall + 0.25
            self.f.status.update(status)
