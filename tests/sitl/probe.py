"""An independent observer of real SITL vehicles (pymavlink, not our link code), for the checks
that must be made after ``fly`` has gone: is each vehicle holding, did PX4 leave OFFBOARD.

Positions are the simulator's truth (PX4 SIH HIL_STATE_QUATERNION, ArduPilot SIM_STATE),
so a hold is judged by where the vehicle really is, not by its wandering estimate.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

os.environ.setdefault("MAVLINK20", "1")

import numpy as np  # noqa: E402
import pymap3d  # noqa: E402
from pymavlink import mavutil  # noqa: E402

PX4_OFFBOARD_MAIN = 6
PX4_HOLD = (4 << 16) | (3 << 24)
ARDUPILOT_HOLD = {17, 5}  # BRAKE, LOITER
ARDUPILOT_GUIDED = 4


@dataclass
class Observation:
    port: int
    autopilot: int | None = None
    heartbeats: list[tuple[float, int, bool]] = field(default_factory=list)  # (t, custom_mode, armed)
    truth: list[tuple[float, float, float, float]] = field(default_factory=list)  # (t, north, east, up)

    @property
    def is_px4(self) -> bool:
        return self.autopilot == mavutil.mavlink.MAV_AUTOPILOT_PX4

    def truth_array(self) -> np.ndarray:
        return np.array(self.truth).reshape(-1, 4)

    def drift_m(self, first_s: float | None = None) -> float:
        """Largest horizontal distance from the first true position (over the first ``first_s``)."""
        a = self.truth_array()
        if first_s is not None and len(a):
            a = a[a[:, 0] <= a[0, 0] + first_s]
        if len(a) < 2:
            return float("nan")
        return float(np.hypot(a[:, 1] - a[0, 1], a[:, 2] - a[0, 2]).max())

    def holding_from(self, window_s: float = 5.0, limit_m: float = 1.0, step_s: float = 0.5) -> float | None:
        """The earliest time from which the vehicle stays within ``limit_m`` of where it is for
        ``window_s`` (horizontally, on truth); ``None`` if it never does within the observation."""
        a = self.truth_array()
        if len(a) < 2:
            return None
        start = a[0, 0]
        while start + window_s <= a[-1, 0]:
            w = a[(a[:, 0] >= start) & (a[:, 0] <= start + window_s)]
            if len(w) >= 2 and np.hypot(w[:, 1] - w[0, 1], w[:, 2] - w[0, 2]).max() < limit_m:
                return float(start)
            start += step_s
        return None

    def speed_ms(self, last_s: float = 1.0) -> float:
        """Mean horizontal speed over the last ``last_s`` seconds of truth."""
        a = self.truth_array()
        a = a[a[:, 0] >= a[-1, 0] - last_s] if len(a) else a
        if len(a) < 2 or a[-1, 0] <= a[0, 0]:
            return float("nan")
        return float(np.hypot(a[-1, 1] - a[0, 1], a[-1, 2] - a[0, 2]) / (a[-1, 0] - a[0, 0]))


def observe(ports: list[int], seconds: float, origin: tuple[float, float, float], *, settle_s: float = 0.0,
            connect_timeout: float = 15.0, time_scale: float = 1.0) -> list[Observation]:
    """Listen to every vehicle for ``seconds`` (after ``settle_s``), asking each for its truth.
    Times are the vehicles' seconds: a swarm sped up ``time_scale`` times is watched for
    ``seconds / time_scale`` of wall time, and its 5 s of holding still is 5 of its seconds."""
    conns = [mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=254, source_component=191,
                                        dialect="common") for port in ports]
    obs = [Observation(port) for port in ports]
    try:
        deadline = time.monotonic() + connect_timeout
        for c, o in zip(conns, obs):
            hb = c.wait_heartbeat(timeout=max(0.1, deadline - time.monotonic()))
            if hb is None:
                raise AssertionError(f"no heartbeat on udp {o.port} within {connect_timeout:g} s")
            o.autopilot = hb.autopilot
            for msgid in (115, 108):  # HIL_STATE_QUATERNION (PX4 SIH), SIM_STATE (ArduPilot)
                c.mav.command_long_send(c.target_system, c.target_component, 511, 0, msgid, 50000, 0, 0, 0, 0, 0)
        start = time.monotonic()
        end = start + (settle_s + seconds) / time_scale
        next_hb = 0.0
        while time.monotonic() < end:
            now = time.monotonic()
            if now >= next_hb:
                next_hb = now + 1.0
                for c in conns:
                    c.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            idle = True
            for c, o in zip(conns, obs):
                while (msg := c.recv_match(blocking=False)) is not None:
                    idle = False
                    t = (time.monotonic() - start) * time_scale
                    kind = msg.get_type()
                    if kind == "HEARTBEAT" and msg.get_srcSystem() == c.target_system \
                            and msg.type != mavutil.mavlink.MAV_TYPE_GCS:
                        o.heartbeats.append((t, msg.custom_mode,
                                             bool(msg.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)))
                    elif t >= settle_s and kind in ("HIL_STATE_QUATERNION", "SIM_STATE"):
                        if kind == "HIL_STATE_QUATERNION":
                            lat, lon, alt = msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3
                        else:
                            lat, lon, alt = msg.lat_int * 1e-7, msg.lon_int * 1e-7, msg.alt
                        if lat == 0 and lon == 0:
                            continue
                        n, e, d = pymap3d.geodetic2ned(lat, lon, alt, *origin)
                        o.truth.append((t - settle_s, float(n), float(e), float(-d)))
            if idle:
                time.sleep(0.005)
    finally:
        for c in conns:
            c.close()
    return obs


def px4_main_mode(custom_mode: int) -> int:
    return (custom_mode >> 16) & 0xFF
