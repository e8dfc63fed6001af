"""The swarm's latest telemetry as arrays, written by sessions, read once per control cycle.

Why arrays and not per-vehicle objects: the control loop needs (N,3) positions every 50 ms
for hundreds of vehicles; sessions write one row per LOCAL_POSITION_NED as it arrives, and
the loop takes a consistent copy in one numpy operation instead of walking N objects.
All times are mission seconds on our clock (:class:`~dgf_mav.link.clock.ScaledClock`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class TelemetryTable:
    def __init__(self, n: int) -> None:
        self.n = n
        self.local = np.zeros((n, 3))  # NED about the vehicle's own EKF origin, m
        self.vel = np.zeros((n, 3))  # NED, m/s
        self.sample_t = np.full(n, -np.inf)  # when the sample was taken, on our clock
        self.arrival_t = np.full(n, -np.inf)  # when its datagram arrived
        self.heard_t = np.full(n, -np.inf)  # last datagram of any kind from the vehicle
        self.offset = np.zeros((n, 3))  # vehicle EKF origin in the mission frame
        self.offset_known = np.zeros(n, dtype=bool)
        self.samples = np.zeros(n, dtype=np.int64)

    def snapshot(self) -> "Snapshot":
        return Snapshot(
            local=self.local.copy(),
            vel=self.vel.copy(),
            sample_t=self.sample_t.copy(),
            arrival_t=self.arrival_t.copy(),
            heard_t=self.heard_t.copy(),
            offset=self.offset.copy(),
        )


@dataclass(frozen=True)
class Snapshot:
    local: np.ndarray
    vel: np.ndarray
    sample_t: np.ndarray
    arrival_t: np.ndarray
    heard_t: np.ndarray
    offset: np.ndarray

    @property
    def ned(self) -> np.ndarray:
        """(N,3) positions in the mission frame (NED about the mission origin)."""
        return self.local + self.offset
