"""Every vehicle's telemetry in the one mission frame.

PX4 reports LOCAL_POSITION_NED about *its own* EKF origin, which in multi-vehicle SITL (and
in the field) is wherever that vehicle initialised: three instances 6 m apart all say x, y ≈ 0.
So each vehicle gets an offset, the NED position of its EKF origin about the mission origin,
computed with pymap3d (an ellipsoidal tangent plane, not a flat-earth approximation), and
``mission = local + offset``. Velocities and accelerations need no conversion: at these
distances the tangent planes are parallel to within microradians.

Where the EKF origin comes from, best first:
1. GPS_GLOBAL_ORIGIN (requested: PX4 does not stream it on the offboard link);
2. HOME_POSITION: home's geodetic position minus home's local x, y, z;
3. a GLOBAL_POSITION_INT and a LOCAL_POSITION_NED with the same ``time_boot_ms``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pymap3d


@dataclass(frozen=True)
class Geodetic:
    lat: float
    lon: float
    alt: float  # metres AMSL (MAVLink altitudes are AMSL; we never mix in the ellipsoid)


class MissionFrame:
    """Local NED about the mission origin."""

    def __init__(self, origin: Geodetic) -> None:
        self.origin = origin

    def ned_of(self, point: Geodetic) -> np.ndarray:
        """(north, east, down) of a geodetic point, metres."""
        o = self.origin
        n, e, d = pymap3d.geodetic2ned(point.lat, point.lon, point.alt, o.lat, o.lon, o.alt)
        return np.array([float(n), float(e), float(d)])

    def geodetic_of(self, ned: np.ndarray) -> Geodetic:
        o = self.origin
        lat, lon, alt = pymap3d.ned2geodetic(float(ned[0]), float(ned[1]), float(ned[2]), o.lat, o.lon, o.alt)
        return Geodetic(float(lat), float(lon), float(alt))

    def offset_from_origin(self, ekf_origin: Geodetic) -> np.ndarray:
        """Offset of a vehicle whose local frame is about ``ekf_origin``."""
        return self.ned_of(ekf_origin)

    def offset_from_reference(self, point: Geodetic, local_ned: np.ndarray) -> np.ndarray:
        """Offset of a vehicle that is at geodetic ``point`` and local ``local_ned`` at once."""
        return self.ned_of(point) - np.asarray(local_ned, dtype=float)


def origin_from_gps_global_origin(msg) -> Geodetic:
    return Geodetic(msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3)


def reference_from_home(msg) -> tuple[Geodetic, np.ndarray]:
    return Geodetic(msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3), np.array([msg.x, msg.y, msg.z])


def reference_from_global(msg) -> Geodetic:
    return Geodetic(msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3)


def to_mission(local: np.ndarray, offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(N,3)`` local NED + ``(N,3)`` offsets → mission ``(N,2)`` [north, east] and altitude ``(N,)``."""
    ned = local + offsets
    return ned[:, :2], -ned[:, 2]
