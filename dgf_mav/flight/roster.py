"""Who is in the game: per-vehicle flags the loop reads every cycle (streamed to, armed by us,
excluded and why), and the rule that takes a vehicle out.

Why vehicles are never re-admitted: a vehicle that went stale or left OFFBOARD has been flying
unobserved (told to hold, or on its own failsafe); putting it back into a swarm that moved on
without it would place it wherever it was left, inside the others' separation margins. It is reported back
(``vehicle_back``) and held out.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from dgf_mav.link.dialects import Mode
from dgf_mav.link.session import VehicleSession

__all__ = ["Roster"]


class Roster:
    def __init__(self, n: int, emit: Callable[..., Any]) -> None:
        self.n = n
        self._emit = emit
        self.streaming = np.zeros(n, dtype=bool)  # vehicles we send setpoints to
        self.in_flight = np.zeros(n, dtype=bool)  # armed by us
        self.excluded = np.zeros(n, dtype=bool)  # out of the game: stale, failsafe, rebooted, battery
        self.reason: list[str | None] = [None] * n
        self._reported_back = np.zeros(n, dtype=bool)
        # heartbeat count when we last changed a vehicle's mode: heartbeats already on their
        # way still show the old mode, so only later ones are judged
        self.mode_ack_heartbeats = [0] * n

    @property
    def active(self) -> np.ndarray:
        return ~self.excluded

    def exclude(self, i: int, reason: str, **data: Any) -> None:
        if self.excluded[i]:
            return
        self.excluded[i] = True
        self.streaming[i] = False
        self.reason[i] = reason
        kind = reason if reason in ("stale", "battery_low") else "failsafe"
        self._emit(kind, uav=i, reason=reason, excluded=True, **data)

    def watch(self, sessions: Sequence[VehicleSession], fresh: np.ndarray, ages: np.ndarray, *,
              judge_modes: bool) -> list[int]:
        """Exclude vehicles that went stale or (once flying by setpoints) left OFFBOARD.

        Returns the vehicles that went stale this cycle: the flight tells them to hold, since
        silence is often a dead downlink on a vehicle that still hears us, and left alone it
        would fly on at its last setpoint (ArduCopter for GUID_TIMEOUT, 3 s) or, on PX4, fall
        to an offboard-loss failsafe that may descend through the swarm."""
        if not self.in_flight.any():
            return []
        stale = [int(i) for i in np.flatnonzero(self.in_flight & ~self.excluded & ~fresh)]
        for i in stale:
            self.exclude(i, "stale", age_s=round(float(ages[i]), 3))
        if judge_modes:
            for s in sessions:
                i = s.index
                if self.excluded[i] or s.heartbeats < self.mode_ack_heartbeats[i] + 2:
                    continue
                if s.mode != Mode.OFFBOARD or not s.armed:
                    self.exclude(i, "left_offboard", mode=s.mode.value if s.mode else None, armed=s.armed)
        back = self.excluded & fresh & ~self._reported_back
        for i in np.flatnonzero(back):
            if self.reason[i] == "stale":
                self._reported_back[i] = True
                self._emit("vehicle_back", uav=int(i), held_out=True)
        return stale

    def low_battery(self, sessions: Sequence[VehicleSession], min_pct: float) -> list[int]:
        """Vehicles in flight and in the game whose reported battery fell below ``min_pct``:
        excluded here (kept as obstacles for the others); the flight tells them to hold."""
        out = []
        if min_pct <= 0:
            return out
        for s in sessions:
            i = s.index
            if self.in_flight[i] and not self.excluded[i] and s.battery_pct is not None and s.battery_pct < min_pct:
                self.exclude(i, "battery_low", battery_pct=s.battery_pct, min_pct=min_pct)
                out.append(i)
        return out

    def summary(self) -> list[dict[str, Any]]:
        return [{"uav": int(i), "reason": self.reason[i]} for i in np.flatnonzero(self.excluded)]
