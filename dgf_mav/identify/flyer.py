"""Fly the excitation script on real vehicles over MAVLink and record what they did.

Why its own small flight and not ``fly``'s: identification wants the setpoints to be exactly
the script's (no controller in the loop, no prediction), one vehicle's script independent of
the others', and a record of every telemetry sample. The link, dialects, commands and the
arming/OFFBOARD/GUIDED sequencing rules are the product's (:mod:`dgf_mav.link`): PX4 gets a
setpoint stream before OFFBOARD, ArduCopter gets GUIDED retried until its estimate is ready,
then NAV_TAKEOFF, and no setpoints until it has climbed.

Safety, like ``fly``: every vehicle has a horizontal fence (radius about where it armed) and an
altitude band; leaving either, losing telemetry, or cancellation (Ctrl-C) ends the script with
zero-velocity setpoints until the vehicle acks HOLD.
"""
from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from dgf_mav.errors import DgfMavError, LinkError
from dgf_mav.identify.record import IdRecord, Recorder
from dgf_mav.identify.script import AXES, Script
from dgf_mav.link.clock import ScaledClock
from dgf_mav.link.commands import CommandError, RetryPolicy
from dgf_mav.link.dialects import Mode
from dgf_mav.link.frames import Geodetic, MissionFrame
from dgf_mav.link.session import VehicleSession
from dgf_mav.link.truth import TRUTH_MESSAGES, truth_velocity
from dgf_mav.link.telemetry import TelemetryTable
from dgf_mav.link.transport import NetworkTransport, Transport
from dgf_mav.link.urls import Endpoint

__all__ = ["IdentifyOptions", "ExcitationFailed", "fly_script"]

M = mavlink
Progress = Callable[[str], None]


class ExcitationFailed(DgfMavError):
    """The script was stopped on a vehicle (fence, altitude, lost telemetry): exit 1."""


@dataclass(frozen=True)
class IdentifyOptions:
    altitude: float = 10.0  # m above where the vehicle armed
    fence_radius: float = 80.0  # m about the arming point
    min_altitude: float = 3.0
    max_altitude: float = 40.0
    rate_hz: float = 20.0  # setpoint rate (fly's control rate)
    ready_timeout_s: float = 90.0  # wall s: ArduCopter needs 30-45 s after a cold start
    climb_timeout_s: float = 60.0
    telemetry_timeout_s: float = 2.0  # mission s without a sample ends the script
    time_scale: float = 1.0
    kp_alt: float = 1.0
    climb_speed: float = 1.5
    land: bool = False
    # Mission s between one vehicle's script start and the next's. Why: PX4 SIH instances are
    # clones (same sensor-noise sequence from boot); flown in step they make the same estimator
    # errors at the same moments, so averaging them measures nothing but one vehicle's noise.
    stagger_s: float = 0.0


class _Vehicle:
    """One vehicle's state during identification: the setpoint it is being sent, its record."""

    def __init__(self, session: VehicleSession) -> None:
        self.s = session
        self.v_sp = np.zeros(3)
        self.a_ff = np.zeros(3)
        self.streaming = False
        self.in_flight = False
        self.anchor = np.zeros(3)
        self.recorder = Recorder()
        self.stopped: str | None = None
        self.segment = -1  # script segment being flown (-1: climb-out, hover)


async def fly_script(endpoints: list[Endpoint], script: Script, opt: IdentifyOptions, *,
                     progress: Progress = print, transport: Transport | None = None,
                     partial: list[Callable[[], IdRecord]] | None = None) -> list[IdRecord]:
    """Fly ``script`` on every vehicle at once; one record per vehicle, in endpoint order.

    ``partial`` receives one callable per vehicle returning its record so far, so a caller
    can still save what was recorded when the run is stopped or cancelled."""
    clock = ScaledClock(opt.time_scale)
    table = TelemetryTable(len(endpoints))
    # Identification works in each vehicle's own local frame; the mission frame is unused.
    frame = MissionFrame(Geodetic(0.0, 0.0, 0.0))
    transport = transport or NetworkTransport()
    vehicles = [_Vehicle(VehicleSession(i, ep, transport=transport, table=table, clock=clock, frame=frame,
                                        position_hz=50.0))
                for i, ep in enumerate(endpoints)]
    tasks: list[asyncio.Task] = []
    if partial is not None:
        partial.extend((lambda v=v: v.recorder.result()) for v in vehicles)
    try:
        for v in vehicles:
            await v.s.open()
            _hook_recorder(v, table)
        tasks.append(asyncio.create_task(_background(vehicles, clock, opt)))
        await asyncio.gather(*(_run_one(v, script, clock, table, opt, progress) for v in vehicles))
    except BaseException:
        await asyncio.shield(_safe_stop(vehicles, clock, progress))
        raise
    finally:
        for task in tasks:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task
        for v in vehicles:
            v.s.close()
    failed = [v for v in vehicles if v.stopped]
    if failed:
        raise ExcitationFailed("; ".join(f"{v.s.label}: {v.stopped}" for v in failed))
    return [v.recorder.result() for v in vehicles]


def _hook_recorder(v: _Vehicle, table: TelemetryTable) -> None:
    """Record every accepted LOCAL_POSITION_NED (the session keeps only the latest)."""
    handlers = v.s._handlers  # the session dispatches by message id; we add a listener to one
    inner = handlers[M.MAVLINK_MSG_ID_LOCAL_POSITION_NED]
    i = v.s.index

    def on_local(msg, now: float) -> None:
        before = int(table.samples[i])
        inner(msg, now)
        if v.in_flight and int(table.samples[i]) > before:
            v.recorder.sample(float(table.sample_t[i]), table.local[i], table.vel[i])

    handlers[M.MAVLINK_MSG_ID_LOCAL_POSITION_NED] = on_local

    def on_truth(msg, now: float) -> None:  # SITL's true state: the dialect already asks for it
        vel = truth_velocity(msg)
        if v.in_flight and vel is not None:
            v.recorder.truth(now, vel)

    for msgid in TRUTH_MESSAGES:
        v.s.subscribe(msgid, on_truth)


async def _background(vehicles: list[_Vehicle], clock: ScaledClock, opt: IdentifyOptions) -> None:
    """Setpoint stream (absolute deadlines), GCS heartbeat and TIMESYNC for every vehicle."""
    period = 1.0 / (opt.rate_hz * opt.time_scale)
    start = time.monotonic()
    k = 0
    while True:
        now = clock.now()
        for v in vehicles:
            if v.streaming:
                v.s.send_setpoint(tuple(v.v_sp), tuple(v.a_ff))
                v.recorder.setpoint(now, v.v_sp, v.a_ff, v.segment)
        if k % max(1, int(opt.rate_hz)) == 0:
            for v in vehicles:
                v.s.send_gcs_heartbeat()
                v.s.send_timesync()
        k += 1
        await asyncio.sleep(max(0.0, start + k * period - time.monotonic()))


async def _run_one(v: _Vehicle, script: Script, clock: ScaledClock, table: TelemetryTable, opt: IdentifyOptions,
                   progress: Progress) -> None:
    s, i = v.s, v.s.index
    await _wait_ready(s, opt)
    name = s.dialect.name
    v.recorder = Recorder(s.target[0], name, [seg.label for seg in script.segments])
    progress(f"{s.label}: {name} sysid {s.target[0]} ready")
    await _configure(s)
    v.anchor = table.local[i].copy()
    ground_z = float(table.local[i, 2])
    target_z = ground_z - opt.altitude
    if s.dialect.setpoints_before_offboard:
        v.streaming = True
        await clock.sleep(1.2)  # PX4 refuses OFFBOARD without a live stream
    await _retry_refused(s, lambda: s.set_mode(Mode.OFFBOARD), opt)
    await s.arm(True)
    v.in_flight = True
    progress(f"{s.label}: armed, climbing to {opt.altitude:g} m")
    if s.dialect.needs_takeoff_command:
        await s.takeoff(opt.altitude)
    deadline = clock.now() + opt.climb_timeout_s
    while abs(float(table.local[i, 2]) - target_z) > 0.5:
        if not s.dialect.needs_takeoff_command or v.streaming:
            v.v_sp = _hold(table.local[i], v.anchor, target_z, opt)
        if clock.now() > deadline:
            raise ExcitationFailed(f"{s.label}: did not reach {opt.altitude:g} m within {opt.climb_timeout_s:g} s")
        await asyncio.sleep(0.02)
    v.anchor = table.local[i].copy()
    v.streaming = True
    wait_until = clock.now() + i * opt.stagger_s
    while clock.now() < wait_until:  # hover where it is until its turn
        v.v_sp = _hold(table.local[i], v.anchor, target_z, opt)
        if (problem := _silent(table, i, clock, opt)) is not None:
            raise ExcitationFailed(f"{s.label}: {problem} while waiting for its turn")
        await asyncio.sleep(0.02)
    progress(f"{s.label}: at {opt.altitude:g} m, script of {script.duration:.0f} s")
    t0 = clock.now()
    v_prev = np.zeros(3)
    shown = -2
    period = 1.0 / opt.rate_hz
    while True:
        t = clock.now() - t0
        if t >= script.duration:
            break
        vel, acc, k = script.setpoint(t, v_prev, table.vel[i].copy(), period)
        v.segment = k
        q = table.local[i]
        if k < 0 or script.segments[k].axis != "down":
            vel[2] = _hold(q, v.anchor, target_z, opt)[2]
        v.v_sp, v.a_ff, v_prev = vel, acc, vel
        problem = _outside(q, v.anchor, ground_z, opt) or _silent(table, i, clock, opt)
        if problem:
            v.stopped = problem
            progress(f"{s.label}: stopping: {problem}")
            break
        if k != shown and k >= 0:
            shown = k
            progress(f"{s.label}: {k + 1}/{len(script.segments)} {script.segments[k].label}")
        await clock.sleep(period / 2)
    await _stop(v, clock, opt)
    progress(f"{s.label}: {'stopped' if v.stopped else 'done'}, holding")


def _hold(q: np.ndarray, anchor: np.ndarray, target_z: float, opt: IdentifyOptions) -> np.ndarray:
    """Gentle position hold at the anchor and the target height (climb-out and hover)."""
    out = np.zeros(3)
    err = anchor[:2] - q[:2]
    norm = float(np.linalg.norm(err))
    out[:2] = 0.5 * err * (min(1.0, 1.0 / max(norm * 0.5, 1e-9)))
    out[2] = float(np.clip(opt.kp_alt * (target_z - q[2]), -opt.climb_speed, opt.climb_speed))
    return out


def _outside(q: np.ndarray, anchor: np.ndarray, ground_z: float, opt: IdentifyOptions) -> str | None:
    dist = float(np.hypot(*(q[:2] - anchor[:2])))
    if dist > opt.fence_radius:
        return f"left the {opt.fence_radius:g} m fence ({dist:.1f} m from the start)"
    alt = ground_z - float(q[2])
    if not opt.min_altitude <= alt <= opt.max_altitude:
        return f"altitude {alt:.1f} m outside {opt.min_altitude:g}-{opt.max_altitude:g} m"
    return None


def _silent(table: TelemetryTable, i: int, clock: ScaledClock, opt: IdentifyOptions) -> str | None:
    age = clock.now() - float(table.arrival_t[i])
    return f"no telemetry for {age:.1f} s" if age > opt.telemetry_timeout_s else None


async def _wait_ready(s: VehicleSession, opt: IdentifyOptions) -> None:
    deadline = time.monotonic() + opt.ready_timeout_s
    while s.target is None or not s.has_position or s.prearm_ok is not True:
        if s.target is not None and not s.has_position and s.dialect and s.dialect.name == "ardupilot":
            await _configure(s)  # ArduCopter streams nothing until asked
        if time.monotonic() > deadline:
            lacking = "heartbeat" if s.target is None else "position" if not s.has_position else "pre-arm checks"
            raise LinkError(f"{s.label}: not ready within {opt.ready_timeout_s:g} s ({lacking})")
        await asyncio.sleep(0.2)


async def _configure(s: VehicleSession) -> None:
    """Ask for the streams the dialect plans (telemetry first, then silence the rest)."""
    quick = RetryPolicy(timeout=0.3, attempts=3, max_timeout=0.6)
    for msgid, hz in sorted(s.dialect.streams.items(), key=lambda kv: kv[1] <= 0):
        with contextlib.suppress(CommandError):
            await s.commands.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, (float(msgid), -1.0 if hz <= 0 else 1e6 / hz),
                                     target_system=s.target[0], target_component=s.target[1], policy=quick)


async def _retry_refused(s: VehicleSession, send: Callable, opt: IdentifyOptions) -> None:
    """ArduCopter refuses GUIDED until its position estimate is good: ask again until the timeout."""
    deadline = time.monotonic() + opt.ready_timeout_s
    while True:
        try:
            await send()
            return
        except CommandError as err:
            if err.result is None or not s.dialect.retry_offboard or time.monotonic() >= deadline:
                raise
        await asyncio.sleep(1.0)


async def _stop(v: _Vehicle, clock: ScaledClock, opt: IdentifyOptions) -> None:
    """Zero velocity until HOLD is acked; then optionally land."""
    v.v_sp = np.zeros(3)
    v.a_ff = np.zeros(3)
    with contextlib.suppress(CommandError, RuntimeError):
        await v.s.set_mode(Mode.HOLD)
        v.streaming = False
    if opt.land:
        with contextlib.suppress(CommandError, RuntimeError):
            await v.s.set_mode(Mode.LAND)
            v.streaming = False
    v.in_flight = False


async def _safe_stop(vehicles: list[_Vehicle], clock: ScaledClock, progress: Progress) -> None:
    """Cancellation or failure: every airborne vehicle gets zero velocity and HOLD."""
    live = [v for v in vehicles if v.in_flight]
    if not live:
        return
    progress(f"stopping {len(live)} vehicle(s): HOLD")
    stream = asyncio.create_task(_background(live, clock, IdentifyOptions()))
    try:
        await asyncio.wait_for(asyncio.gather(*(_stop(v, clock, IdentifyOptions()) for v in live),
                                              return_exceptions=True), timeout=10.0)
    except asyncio.TimeoutError:
        progress("HOLD not acknowledged by every vehicle within 10 s")
    finally:
        stream.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await stream
