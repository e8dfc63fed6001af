"""Waiting until every vehicle can be flown: heartbeat, position, origin, estimator, message rates.

Each vehicle is configured as soon as it answers (streams the loop uses first, the rest turned
off), the origin is asked for once a second until it arrives, and a vehicle is ready when its
session reports nothing missing.

Why the timeout counts from the last *progress* and not from the start: a cold ArduCopter
needs 30-45 s before its EKF can fly GUIDED (measured: origin set at 20 s, "EKF3 IMU0 is
using GPS" at 41 s, with 20 s of silence between), a PX4 five, and a fixed deadline that
fits one fails the other or makes a dead link wait minutes. A vehicle that is not ready fails
the wait only when nothing about it has changed for ``timeout_s`` (no first heartbeat, no new
EKF flag, GPS fix or STATUSTEXT, nothing newly satisfied) -- except while it is alive
(heartbeats) and still converging (lacking only what comes with time: position, origin, an
EKF using GPS), which is progress too. A hard cap of ``HARD_CAP_FACTOR`` times the timeout
keeps a GPS that never gets a fix from holding the swarm on the ground for ever. What each
vehicle still waits for is in the events when it changes (``vehicle_waiting``), on the
terminal every few seconds (``ready_wait``) and on the status line (``waiting_line``); the
timeout message names the vehicles and their URLs, because "3 of 8 not ready" without them
sends the operator hunting.
"""
from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Awaitable, Callable
from typing import Any

from pymavlink.dialects.v20 import common as M

from dgf_mav.errors import LinkError
from dgf_mav.flight.fleet import Fleet, short_list
from dgf_mav.link.commands import RetryPolicy
from dgf_mav.link.session import VehicleSession

__all__ = ["HARD_CAP_FACTOR", "configure", "not_ready_message", "quietly", "wait_ready", "waiting_text"]


async def quietly(coro: Awaitable[Any]) -> None:
    """Await a best-effort link action: a refusal or silence is not an error here."""
    with contextlib.suppress(LinkError):
        await coro


async def configure(s: VehicleSession) -> None:
    """Ask for what the loop uses first, then silence the rest; refusals are not fatal."""
    quick = RetryPolicy(timeout=0.3, attempts=3, max_timeout=0.6)
    plan = sorted(s.dialect.streams.items(), key=lambda kv: kv[1] <= 0)
    for msgid, hz in plan:
        interval = -1.0 if hz <= 0 else 1e6 / hz
        await quietly(s.commands.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, (float(msgid), interval),
                                         target_system=s.target[0], target_component=s.target[1], policy=quick))
    for msgid in (M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, M.MAVLINK_MSG_ID_HOME_POSITION):
        await quietly(s.commands.command(M.MAV_CMD_REQUEST_MESSAGE, (float(msgid),), target_system=s.target[0],
                                         target_component=s.target[1], policy=quick))


HARD_CAP_FACTOR = 10.0
SUMMARY_EVERY_S = 5.0
HEARTBEAT_LIVE_S = 3.0  # heartbeats are 1 Hz: three missed and the vehicle no longer counts as alive
SELF_RESOLVING = frozenset({"position", "origin", "estimator", "SYS_STATUS"})


async def wait_ready(fleet: Fleet, *, timeout_s: float, spawn: Callable[[Awaitable[Any], str], asyncio.Task],
                     emit: Callable[..., Any], progress: Callable[[int, int], None],
                     waiting_line: Callable[[str], None] | None = None) -> None:
    """Return when every vehicle is ready; :class:`LinkError` once one makes no progress for
    ``timeout_s`` wall seconds. ``waiting_line`` gets the status line's "who waits for what"."""
    n = len(fleet)
    started = time.monotonic()
    hard_deadline = started + HARD_CAP_FACTOR * timeout_s
    configured: dict[int, asyncio.Task] = {}
    keys: dict[int, tuple] = {}
    last_progress = {s.index: started for s in fleet}
    shown: dict[int, list[str]] = {}
    heartbeats: dict[int, int] = {}
    last_heartbeat: dict[int, float] = {}
    next_origin_request = 0.0
    next_summary = started + SUMMARY_EVERY_S
    while True:
        now = time.monotonic()
        for s in fleet:
            if s.target is not None and s.index not in configured:
                configured[s.index] = spawn(configure(s), f"configure {s.index}")
        if now >= next_origin_request:
            next_origin_request = now + 1.0
            for s in fleet:
                if s.target is not None and not s.has_origin:
                    spawn(quietly(s.request_message(M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN)), "origin")
        waiting = {s.index: s.waiting_for() for s in fleet}
        for i, task in configured.items():
            if not task.done():
                waiting[i].append("message rates")
        for s in fleet:
            key = (s.progress_key(), bool(waiting[s.index]))
            if keys.get(s.index) != key:
                keys[s.index] = key
                last_progress[s.index] = now
            if heartbeats.get(s.index) != s.heartbeats:
                heartbeats[s.index] = s.heartbeats
                last_heartbeat[s.index] = now
            if now - last_heartbeat.get(s.index, -1e9) < HEARTBEAT_LIVE_S and converging(s):
                last_progress[s.index] = now  # alive and its estimator still settling: keep waiting
            items = [w.split(" (")[0] for w in waiting[s.index]]  # an event when the list changes,
            if items != shown.get(s.index):                       # not on every new detail
                shown[s.index] = items
                if items:
                    emit("vehicle_waiting", uav=s.index, url=str(s.endpoint), missing=waiting[s.index])
                else:
                    emit("vehicle_ready", uav=s.index, after_s=round(now - started, 1))
        fleet.check_sysids(emit)
        fleet.check_autopilots(emit)
        ready = sum(1 for w in waiting.values() if not w)
        progress(ready, n)
        text = waiting_text(waiting)
        if waiting_line is not None:
            waiting_line(text)
        if now >= next_summary and ready < n:  # the terminal's line for a long boot (ArduCopter: 30-45 s)
            next_summary = now + SUMMARY_EVERY_S
            emit("ready_wait", ready=ready, n=n, after_s=round(now - started), waiting=text)
        if ready == n:
            emit("ready", n=n, after_s=round(now - started, 1))
            return
        stuck = {i: w for i, w in waiting.items() if w and now - last_progress[i] >= timeout_s}
        if stuck or now >= hard_deadline:
            limit = timeout_s if stuck else hard_deadline - started
            raise LinkError(not_ready_message(fleet, stuck or {i: w for i, w in waiting.items() if w}, limit,
                                              progress_rule=bool(stuck)))
        await asyncio.sleep(0.05)


def converging(s: VehicleSession) -> bool:
    """Whether what the vehicle lacks comes by itself with time (a position estimate, its
    origin, an EKF using GPS), rather than needing the operator (a failed pre-arm check
    while the estimate is good, a vehicle that never answers)."""
    missing = set(s.missing())
    return s.target is not None and bool(missing & SELF_RESOLVING)


def waiting_text(waiting: dict[int, list[str]], limit: int = 3) -> str:
    """``"2: estimator (GPS no fix); 5: heartbeat (+1 more)"`` for the status line."""
    lacking = [f"{i}: {', '.join(w)}" for i, w in waiting.items() if w]
    more = f" (+{len(lacking) - limit} more)" if len(lacking) > limit else ""
    return "; ".join(lacking[:limit]) + more


def not_ready_message(fleet: Fleet, waiting: dict[int, list[str]], timeout_s: float, *,
                      progress_rule: bool = True) -> str:
    n = len(fleet)
    silent = [str(fleet[i].endpoint) for i, w in waiting.items() if "heartbeat" in w and not fleet[i].has_position]
    if silent:
        return f"no MAVLink from {len(silent)} of {n} vehicles within {timeout_s:g} s: {short_list(silent)}"
    lacking = [f"{fleet[i].endpoint} ({', '.join(w)})" for i, w in waiting.items() if w]
    why = f"no progress for {timeout_s:g} s" if progress_rule else f"still waiting after {timeout_s:g} s"
    return f"{len(lacking)} of {n} vehicles not ready ({why}): {short_list(lacking)}"
