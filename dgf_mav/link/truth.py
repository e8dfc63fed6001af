"""The simulator's true state of each vehicle, where a SITL autopilot streams it.

The estimators' positions wander by metres on SITL (PX4 SIH's simulated GPS: 1-4 m at
rest), so a flight judged on them can hide a collision or invent one. Both SITL autopilots
can send what their physics really did, when asked (MAV_CMD_SET_MESSAGE_INTERVAL):

* PX4 (SIH): HIL_STATE_QUATERNION (115), filled from the ``vehicle_*_groundtruth`` topics
  that SIH publishes; latitude/longitude in 1e-7 degrees, velocity in cm/s.
* ArduPilot SITL: SIM_STATE (108), its simulator's state (sent with SIMSTATE, 164); the
  ``lat_int``/``lon_int`` extension in 1e-7 degrees, ``vn``/``ve``/``vd`` in m/s.

Real vehicles send neither, so the table simply stays empty and the flight is judged on the
estimates as before. Positions are converted to the mission frame through the mission
origin (pymap3d), the same conversion the homes were placed with; altitude is kept as given
(AMSL) and converted too, but the metrics are horizontal.
"""
from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from dgf_mav.link.frames import Geodetic, MissionFrame

__all__ = ["TRUTH_MESSAGES", "TruthTable", "truth_velocity"]

TRUTH_MESSAGES = frozenset({mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, mavlink.MAVLINK_MSG_ID_SIM_STATE})


def truth_velocity(msg: mavlink.MAVLink_message) -> tuple[float, float, float] | None:
    """The true NED velocity (m/s) in a HIL_STATE_QUATERNION or SIM_STATE; None for any other
    message, one not simulated yet (all zeros, no position), or one with a non-finite field."""
    msgid = msg.get_msgId()
    if msgid == mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION:
        placed = msg.lat != 0 or msg.lon != 0
        vel = (msg.vx * 1e-2, msg.vy * 1e-2, msg.vz * 1e-2)
    elif msgid == mavlink.MAVLINK_MSG_ID_SIM_STATE:
        placed = bool(getattr(msg, "lat_int", 0) or getattr(msg, "lon_int", 0) or msg.lat or msg.lon)
        vel = (float(msg.vn), float(msg.ve), float(msg.vd))
    else:
        return None
    if not placed or not all(math.isfinite(v) and abs(v) < 1e3 for v in vel):
        return None
    return vel


class TruthTable:
    """Latest true position/velocity per vehicle (mission frame NED), written as messages arrive."""

    def __init__(self, n: int, frame: MissionFrame) -> None:
        self.n = n
        self.frame = frame
        self.ned = np.full((n, 3), np.nan)
        self.vel = np.full((n, 3), np.nan)
        self.arrival_t = np.full(n, -np.inf)
        self.samples = np.zeros(n, dtype=np.int64)

    @property
    def available(self) -> bool:
        """Every vehicle has sent its truth at least once."""
        return bool(self.n) and bool((self.samples > 0).all())

    def on_message(self, i: int, msg: mavlink.MAVLink_message, now: float) -> bool:
        """Take a HIL_STATE_QUATERNION or SIM_STATE of vehicle ``i``; False if it was unusable."""
        msgid = msg.get_msgId()
        if msgid == mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION:
            lat, lon, alt = msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3
            vel = (msg.vx * 1e-2, msg.vy * 1e-2, msg.vz * 1e-2)
        elif msgid == mavlink.MAVLINK_MSG_ID_SIM_STATE:
            lat_int, lon_int = getattr(msg, "lat_int", 0), getattr(msg, "lon_int", 0)
            if lat_int or lon_int:
                lat, lon = lat_int * 1e-7, lon_int * 1e-7
            else:  # older senders: float degrees only (about 1 m resolution at 47 degrees)
                lat, lon = float(msg.lat), float(msg.lon)
            alt = float(msg.alt)
            vel = (float(msg.vn), float(msg.ve), float(msg.vd))
        else:
            return False
        if not (math.isfinite(lat) and math.isfinite(lon) and -90 <= lat <= 90 and -180 <= lon <= 180) \
                or (lat == 0.0 and lon == 0.0) or not all(math.isfinite(v) for v in vel):
            return False  # not simulated yet (zeros), or garbage
        ned = self.frame.ned_of(Geodetic(lat, lon, alt))
        if not np.isfinite(ned).all() or np.abs(ned[:2]).max() > 1e5:
            return False
        self.ned[i] = ned
        self.vel[i] = vel
        self.arrival_t[i] = now
        self.samples[i] += 1
        return True
