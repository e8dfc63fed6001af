"""The safe stop: every airborne vehicle out of OFFBOARD into Hold, at rest, within a bounded time.

Used for an operator abort, a link failure, a stall and a failed task alike. Two cases differ:

* the control loop still runs: it streams zero velocities (phase ``hold``) until each vehicle
  acks Hold, so PX4 never sees the stream stop while it is still in OFFBOARD;
* the loop is gone (it was the task that failed): zeros are streamed from here instead;
* after a stall nothing is streamed at all: the vehicles' own failsafe has had them, and a
  fresh stream would drag them back into a game that moved on; Hold is asked for by command.

The whole stop is bounded (``safe_stop_timeout_s``): an autopilot that never acks must not
keep the record from being written.
"""
from __future__ import annotations

import asyncio
import contextlib
from typing import TYPE_CHECKING

import numpy as np

from dgf_mav.flight import phases
from dgf_mav.flight.supervisor import TaskFailure, TaskHung

if TYPE_CHECKING:
    from dgf_mav.flight.flight import Flight

__all__ = ["on_failure", "on_stall", "safe_stop", "watchdog_tick"]


async def safe_stop(f: "Flight") -> None:
    try:
        await asyncio.wait_for(_stop(f), f.opt.safe_stop_timeout_s)
    except asyncio.TimeoutError:
        f.event("safe_stop_timeout", timeout_s=f.opt.safe_stop_timeout_s)


async def _stop(f: "Flight") -> None:
    if not f.roster.in_flight.any():
        f.roster.streaming[:] = False
        return
    f.paused = True
    f._dgf_done.set()
    loop_gone = f._loop_task is None or f._loop_task.done()
    rest = asyncio.ensure_future(_rest_stream(f)) if loop_gone and not f.stall.stalled else None
    try:
        await phases.hold_all(f)
        if f._land_requested:
            await phases.land_all(f)
    finally:
        if rest is not None:
            rest.cancel()


async def _rest_stream(f: "Flight") -> None:
    """Zero-velocity setpoints to whoever is still streamed, for a safe stop without a loop."""
    while True:
        for i in np.flatnonzero(f.roster.streaming):
            f.sessions[i].send_setpoint((0.0, 0.0, 0.0))
        await asyncio.sleep(f.period_wall)


def on_stall(f: "Flight", gap_wall_s: float) -> None:
    """The loop did not run for ``gap_wall_s``: the vehicles are on their own failsafe now, so
    nothing is streamed again and the flight ends with the safe stop (Hold by command)."""
    f.roster.streaming[:] = False
    f.stats.stalls += 1
    f.supervisor.pause_beats()  # the loop was not hung: the whole process was held
    f.event("stall", gap_s=round(gap_wall_s * f.clock.scale, 3), limit_s=round(f.stall.limit * f.clock.scale, 3),
            phase=f.phase)
    f.abort("stall")


def on_failure(f: "Flight", failure: TaskFailure) -> None:
    """A supervised task failed: record why, then the safe stop (through the abort path)."""
    f.error = failure.message
    err = failure.error
    with contextlib.suppress(Exception):  # a broken sink must not keep the safe stop from happening
        f.event("internal_error", task=failure.task, error=f"{type(err).__name__}: {err}"[:500])
    f.abort("internal_error")


def watchdog_tick(f: "Flight", gap_s: float) -> None:
    """The watchdog's view of the loop: a stall (whole process held) or a stuck loop task (a bug)."""
    stuck = f.stall.watchdog(gap_s)
    if stuck is not None and f._loop_task is not None and not f._loop_task.done():
        f._loop_task.cancel()  # stuck in an await: the safe stop streams zeros instead
        f.supervisor.fail("control-loop", TaskHung(f"control loop has not cycled for {stuck:.2f} s"))
