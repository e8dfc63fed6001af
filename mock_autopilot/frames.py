"""Geodetic view of the swarm: each vehicle's local NED origin is its spawn point.

PX4 multi-vehicle SITL reports LOCAL_POSITION_NED about each vehicle's own EKF origin, while
GLOBAL_POSITION_INT is consistent across vehicles; the ground controller must convert. The
mock reproduces that with pymap3d (no hand-rolled geodesy). Converting one vehicle at a time
costs ~80 µs in pymap3d, so all vehicles are converted in one vectorised call and the result
is reused until the physics has moved on by ``max_age`` seconds.
"""
from __future__ import annotations

import numpy as np
import pymap3d

from mock_autopilot.estimate import EstimatorModel
from mock_autopilot.physics import SwarmPhysics

DEFAULT_ORIGIN = (47.397742, 8.545594, 488.0)


class Frames:
    """Spawn points (mission frame) → per-vehicle geodetic origins and positions."""

    def __init__(
        self,
        physics: SwarmPhysics,
        *,
        origin: tuple[float, float, float],
        spawn_ne: np.ndarray,
        max_age: float = 0.01,
    ) -> None:
        self.physics = physics
        self.origin = origin
        self.spawn_ned = np.zeros((physics.n, 3))
        self.spawn_ned[:, :2] = spawn_ne
        lat0, lon0, alt0 = origin
        lat, lon, alt = pymap3d.ned2geodetic(
            self.spawn_ned[:, 0], self.spawn_ned[:, 1], self.spawn_ned[:, 2], lat0, lon0, alt0
        )
        self.spawn_lla = np.column_stack([lat, lon, alt])
        self.max_age = max_age
        self._cache_time = -np.inf
        self._lla = self.spawn_lla.copy()
        self.noise = np.zeros((physics.n, 3))  # GPS-like offset in local NED metres
        # The estimator's error (mock_autopilot.estimate): the physics is the estimate the
        # autopilot flies, the truth is that minus the error. None: the estimate is the truth.
        self.estimator: EstimatorModel | None = None

    def lla(self, i: int) -> tuple[float, float, float]:
        """(lat deg, lon deg, alt m AMSL) of vehicle ``i`` now (within ``max_age``)."""
        t = self.physics.time
        if t - self._cache_time >= self.max_age or t < self._cache_time:
            p = self.physics.pos + self.noise
            s = self.spawn_lla
            lat, lon, alt = pymap3d.ned2geodetic(p[:, 0], p[:, 1], p[:, 2], s[:, 0], s[:, 1], s[:, 2])
            self._lla = np.column_stack([lat, lon, alt])
            self._cache_time = t
        row = self._lla[i]
        return float(row[0]), float(row[1]), float(row[2])

    def reported_velocity(self, i: int) -> np.ndarray:
        """Vehicle ``i``'s velocity as its estimator reports it: what it flies plus the report bias."""
        return self.physics.vel[i] + self.physics.vel_bias[i]

    def true_velocity(self, i: int) -> np.ndarray:
        """Vehicle ``i``'s velocity where the simulator has it: the estimate minus its error."""
        if self.estimator is None:
            return self.physics.vel[i]
        return self.physics.vel[i] - self.estimator.velocity_offset(i)

    def true_lla(self, i: int) -> tuple[float, float, float]:
        """Vehicle ``i`` where the simulator has it, without the GPS-like wander (SIMSTATE)."""
        p, s = self.physics.pos[i], self.spawn_lla[i]
        if self.estimator is not None:
            p = p - self.estimator.pos[i]
        lat, lon, alt = pymap3d.ned2geodetic(p[0], p[1], p[2], s[0], s[1], s[2])
        return float(lat), float(lon), float(alt)

    def mission_position(self) -> np.ndarray:
        """``(n, 3)`` NED metres in the mission frame (spawn offset + local position)."""
        return self.spawn_ned + self.physics.pos
