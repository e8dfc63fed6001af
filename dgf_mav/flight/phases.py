"""The vehicle-side sequences of a flight: OFFBOARD/GUIDED entry, arming, climb-out, Hold, landing.

Functions of the :class:`~dgf_mav.flight.flight.Flight` they act for, kept apart from the
flight's script so that each reads as the autopilot conversation it is: what we ask, what a
refusal means, when a vehicle counts as done.
"""
from __future__ import annotations

import asyncio
import time
from collections.abc import Awaitable, Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from pymavlink.dialects.v20 import common as M

from dgf_mav.errors import CommandError, LinkError
from dgf_mav.flight.readiness import quietly
from dgf_mav.flight.safety import EnvelopeConfig, SafetyEnvelope, mission_fence
from dgf_mav.link.dialects import Mode
from dgf_mav.link.session import VehicleSession

if TYPE_CHECKING:
    from dgf_mav.flight.flight import Flight

__all__ = ["arm", "climb", "enter_offboard", "hold_all", "land_all", "make_envelope", "retry_refused",
           "takeoff_altitude"]


async def enter_offboard(f: "Flight", s: VehicleSession) -> None:
    if s.dialect is not None and s.dialect.retry_offboard:
        await retry_refused(f, s, lambda: s.set_mode(Mode.OFFBOARD), "offboard_refused")
    else:
        await s.set_mode(Mode.OFFBOARD)
    f.roster.mode_ack_heartbeats[s.index] = s.heartbeats


async def retry_refused(f: "Flight", s: VehicleSession, send: Callable[[], Awaitable[Any]], kind: str) -> None:
    """Ask again while the vehicle refuses (ArduCopter's GUIDED before its position estimate
    is good), up to the ready timeout; silence (no ack) is not retried here: the command
    sender already did."""
    deadline = time.monotonic() + f.opt.ready_timeout_s
    reported = False
    while True:
        try:
            await send()
            return
        except CommandError as err:
            if err.result is None or time.monotonic() >= deadline:
                raise
            if not reported:
                reported = True
                f.event(kind, uav=s.index, error=str(err))
        await f.clock.sleep(1.0)


def takeoff_altitude(f: "Flight", s: VehicleSession) -> float:
    """NAV_TAKEOFF altitude for ``s``: ArduCopter takes metres above its home (where it
    armed), the mission holds metres above the mission origin."""
    i = s.index
    ground = -float(f.table.local[i, 2] + f.table.offset[i, 2])
    return max(1.0, f.mission.swarm.altitude - ground)


async def arm(f: "Flight", s: VehicleSession) -> None:
    await s.arm(True)
    # Heartbeats already on their way still say "disarmed": judge the mode only on later ones.
    f.roster.mode_ack_heartbeats[s.index] = s.heartbeats
    # Climb out at once: on a lossy link the last arm ack can take many seconds, and PX4
    # disarms a vehicle that has not taken off within COM_DISARM_PRFLT (10 s).
    i = s.index
    f.anchor[i] = f.table.local[i, :2] + f.table.offset[i, :2]
    f.roster.in_flight[i] = True


async def climb(f: "Flight") -> None:
    f.cycle.envelope = make_envelope(f, f.anchor)
    f.phase = "climb"
    f.event("climb", altitude=f.mission.swarm.altitude)
    deadline = f.clock.now() + f.opt.climb_timeout_s
    target = f.mission.swarm.altitude
    while True:
        alt = -f.table.snapshot().ned[:, 2]
        ok = (np.abs(alt - target) <= f.opt.climb_tolerance_m) | f.roster.excluded
        if ok.all():
            return
        if f.clock.now() > deadline:
            f.event("climb_timeout", below=int((~ok).sum()))
            return
        await asyncio.sleep(0.02)


def make_envelope(f: "Flight", start: np.ndarray) -> SafetyEnvelope:
    m = f.mission
    fence = mission_fence(m, extra_points=start if m.safety.geofence is None else None)
    cfg = EnvelopeConfig(fence=fence, width=m.vehicle.width, min_altitude=m.safety.min_altitude,
                         max_altitude=m.safety.max_altitude, max_speed=m.control.max_speed,
                         max_accel=m.control.max_accel)
    f.event("envelope", fence=[[round(float(x), 2) for x in p] for p in fence],
                min_altitude=cfg.min_altitude, max_altitude=cfg.max_altitude, horizon_s=cfg.horizon_s)
    return SafetyEnvelope(cfg, f.n)


async def hold_all(f: "Flight") -> None:
    """Zero-velocity setpoints until each vehicle acks Hold, then stop streaming to it."""
    f.phase = "hold"
    roster = f.roster

    async def hold(s: VehicleSession) -> None:
        try:
            await s.set_mode(Mode.HOLD)
        except LinkError as err:
            f.event("hold_failed", uav=s.index, error=str(err))
            return
        roster.streaming[s.index] = False

    live = [s for s in f.sessions if roster.in_flight[s.index] and not roster.excluded[s.index]]
    await asyncio.gather(*(hold(s) for s in live))
    # Excluded vehicles that still answer get Hold too: never leave one in OFFBOARD.
    await asyncio.gather(*(quietly(s.set_mode(Mode.HOLD)) for s in f.sessions
                           if roster.in_flight[s.index] and roster.excluded[s.index] and s.mode == Mode.OFFBOARD))
    f.event("hold", vehicles=len(live))


async def land_all(f: "Flight") -> None:
    f.phase = "land"
    targets = [s for s in f.sessions if f.roster.in_flight[s.index] and s.target is not None]
    await asyncio.gather(*(quietly(s.set_mode(Mode.LAND)) for s in targets))
    f.roster.streaming[:] = False
    f.event("land", vehicles=len(targets))
    deadline = f.clock.now() + f.opt.land_timeout_s
    while f.clock.now() < deadline:
        if all(s.landed_state == M.MAV_LANDED_STATE_ON_GROUND or not s.armed for s in targets):
            break
        await asyncio.sleep(0.05)
    await asyncio.gather(*(quietly(s.arm(False)) for s in targets if s.armed))
    f.event("landed", disarmed=sum(1 for s in targets if not s.armed))
