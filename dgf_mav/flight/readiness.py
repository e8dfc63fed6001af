"""Waiting until every vehicle can be flown: heartbeat, position, origin, message rates set.

Each vehicle is configured as soon as it answers (streams the loop uses first, the rest turned
off), the origin is asked for once a second until it arrives, and a vehicle is ready when its
session reports nothing missing. On a timeout the message names the silent or lacking vehicles,
because "3 of 8 not ready" without the URLs sends the operator hunting.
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

__all__ = ["configure", "quietly", "wait_ready"]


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


async def wait_ready(fleet: Fleet, *, timeout_s: float, spawn: Callable[[Awaitable[Any], str], asyncio.Task],
                     emit: Callable[..., Any], progress: Callable[[int, int], None]) -> None:
    n = len(fleet)
    deadline = time.monotonic() + timeout_s
    configured: dict[int, asyncio.Task] = {}
    next_origin_request = 0.0
    while True:
        for s in fleet:
            if s.target is not None and s.index not in configured:
                configured[s.index] = spawn(configure(s), f"configure {s.index}")
        if time.monotonic() >= next_origin_request:
            next_origin_request = time.monotonic() + 1.0
            for s in fleet:
                if s.target is not None and not s.has_origin:
                    spawn(quietly(s.request_message(M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN)), "origin")
        waiting = {s.index: s.missing() for s in fleet}
        for i, task in configured.items():
            if not task.done():
                waiting[i].append("message rates")
        fleet.check_sysids(emit)
        ready = sum(1 for w in waiting.values() if not w)
        progress(ready, n)
        if ready == n:
            emit("ready", n=n)
            return
        if time.monotonic() >= deadline:
            raise LinkError(not_ready_message(fleet, waiting, timeout_s))
        await asyncio.sleep(0.05)


def not_ready_message(fleet: Fleet, waiting: dict[int, list[str]], timeout_s: float) -> str:
    n = len(fleet)
    silent = [str(fleet[i].endpoint) for i, w in waiting.items() if "heartbeat" in w and not fleet[i].has_position]
    if silent:
        return f"no MAVLink from {len(silent)} of {n} vehicles within {timeout_s:g} s: {short_list(silent)}"
    lacking = [f"{fleet[i].endpoint} ({', '.join(w)})" for i, w in waiting.items() if w]
    return f"{len(lacking)} of {n} vehicles not ready within {timeout_s:g} s: {short_list(lacking)}"
