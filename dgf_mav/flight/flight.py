"""The ground controller's script: connect, audit, arm, climb, fly the game, hold, stop safely.

One :class:`Flight` owns a :class:`~dgf_mav.flight.fleet.Fleet` of vehicle sessions and one
control loop on absolute deadlines (``dt / time_scale`` wall seconds); each cycle is the pure
:class:`~dgf_mav.flight.cycle.ControlCycle` (snapshot → predict → controller → guidance →
envelope) plus the I/O owned here: setpoints out, record, metrics, observers. The phases are
plain awaits in :meth:`Flight._mission`; the operator API only flips flags the loop and the
phases read, so a signal handler, an MQTT message or the web view can call it alike.

Supervised (:mod:`~dgf_mav.flight.supervisor`): a task that raises or hangs, an exception in a
socket callback, a record/tlog/status write that fails — each makes the safe stop
(:mod:`~dgf_mav.flight.stop`), an ``internal_error`` event, ``error`` in metrics.json and
:class:`~dgf_mav.errors.InternalError` out of :meth:`Flight.run` (exit 4). A loop that did
not run for ``stall_limit_s`` never streams again (:mod:`~dgf_mav.flight.stall`).
"""
from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Awaitable, Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dgf_mav.analysis.metrics import MetricsAccumulator
from dgf_mav.analysis.truth import TruthScorer
from dgf_mav.analysis.settle import SettleRule
from dgf_mav.core.interface import ControllerFactory, SwarmController, resolve_controller
from dgf_mav.core.separation import stopping_points
from dgf_mav.errors import DgfMavError, InternalError
from dgf_mav.flight import phases
from dgf_mav.flight.backstops import audit as audit_backstops
from dgf_mav.flight.cycle import ControlCycle, CycleInput
from dgf_mav.flight.events import EventLog
from dgf_mav.flight.fleet import Fleet
from dgf_mav.flight.game_step import after_game_step
from dgf_mav.flight.options import OPERATOR_COMMANDS, FlightOptions, Observer
from dgf_mav.flight.predictor import bind_braking, bind_profiles, make_predictor
from dgf_mav.flight.readiness import quietly, wait_ready
from dgf_mav.flight.roster import Roster
from dgf_mav.flight.safety import SafetyEnvelope
from dgf_mav.flight.overload import OverloadWatch, on_overload
from dgf_mav.flight.scheduler import LoopStats, Ticker
from dgf_mav.flight.outputs import Outputs
from dgf_mav.flight.stall import StallWatch
from dgf_mav.flight.stop import on_failure, on_stall, safe_stop, watchdog_tick
from dgf_mav.flight.status import StatusView
from dgf_mav.flight.summary import finish
from dgf_mav.flight.supervisor import GuardedTlog, Supervisor
from dgf_mav.link.clock import ScaledClock
from dgf_mav.link.dialects import Mode
from dgf_mav.link.frames import Geodetic, MissionFrame
from dgf_mav.link.session import VehicleSession
from dgf_mav.link.telemetry import TelemetryTable
from dgf_mav.link.truth import TruthTable
from dgf_mav.link.tlog import TlogWriter
from dgf_mav.link.transport import NetworkTransport, Transport
from dgf_mav.link.urls import Endpoint
from dgf_mav.mission import Mission
from dgf_mav.mission.scenario import make_controller
from dgf_mav.record import RecordWriter

OVERLOAD_WINDOW_S = 4.0  # mission seconds of control periods the overload rule judges

__all__ = ["Flight", "FlightOptions", "Observer"]


class Flight:
    """One flight of one swarm; ``await flight.run()`` returns the metrics dict. ``controller``: a
    :class:`~dgf_mav.core.interface.SwarmController`, a factory ``(mission, n)``, or the mission's DGF."""

    def __init__(
        self,
        mission: Mission,
        endpoints: list[Endpoint],
        *,
        options: FlightOptions = FlightOptions(),
        out_dir: str | Path | None = None,
        transport: Transport | None = None,
        observer: Observer | None = None,
        status: StatusView | None = None,
        rx_taps: Sequence[Callable[[int], Callable[[bytes], None]]] = (),
        controller: SwarmController | ControllerFactory | None = None,
    ) -> None:
        if len(endpoints) != mission.swarm.count:
            mission = mission.with_overrides(**{"swarm.count": len(endpoints)})
        self.mission = mission
        self.endpoints = endpoints
        self.n = n = len(endpoints)
        self.opt = options
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self.transport = transport or NetworkTransport()
        self.status = status or StatusView(quiet=True)
        self.clock = ScaledClock(options.time_scale)
        o = mission.origin
        self.frame = MissionFrame(Geodetic(o.lat, o.lon, o.alt))
        self.table = TelemetryTable(n)
        self.controller = resolve_controller(controller, mission, n,
                                             lambda m, k: make_controller(m, algo=options.algo, n=k))
        self.predictor = make_predictor(options.predictor, tau=options.tau,
                                        a_max=min(options.vehicle_accel, mission.control.max_accel),
                                        response=mission.vehicle.response)
        self.cycle = ControlCycle.for_mission(mission, self.controller, self.predictor, n)
        self.metrics = MetricsAccumulator(mission, n)
        self.truth = TruthTable(n, self.frame)  # simulator truth (SITL only): scored, never flown on
        self.truth_scorer = TruthScorer(mission, n, self.truth, self.out_dir)
        self.settle = SettleRule(options.settle_s)
        self.period_wall = mission.control.dt / options.time_scale
        self.stats = LoopStats(self.period_wall, options.time_scale)
        self.supervisor = Supervisor(lambda failure: on_failure(self, failure))
        self.outputs = Outputs(self)
        self.events = EventLog(mission_t=lambda: self._mission_t, flight_t=self.clock.now, status=self.status,
                               observer=observer, on_sink_error=self.supervisor.fail)
        self.overload = OverloadWatch(int(round(OVERLOAD_WINDOW_S / mission.control.dt)),
                                      lambda ratio: on_overload(self, ratio))
        self.stall = StallWatch((options.stall_limit_s or 1.0) / options.time_scale, lambda gap: on_stall(self, gap),
                                streaming=lambda: bool(self.roster.streaming.any()))
        self.roster = Roster(n, self.event)
        self.fleet = Fleet([], self.clock)
        self._rx_taps = list(rx_taps)  # per vehicle index: who else sees its datagrams (GCS mirror, loss meter)
        self._attached: list[tuple[str, Awaitable[Any]]] = []
        self.record: RecordWriter | None = None
        self.tlog: TlogWriter | None = None
        # flight state, read by the loop every cycle
        self.phase = "connect"
        self.paused = False
        self.anchor = np.zeros((n, 2))  # climb-out: hold the spawn points
        self._hold_at = np.zeros((n, 2))  # pause: hold where each vehicle was
        self._dgf_start: float | None = None
        self._paused_total = 0.0
        self._paused_since: float | None = None
        self._mission_t = 0.0
        self._out = None
        self._dgf_done = asyncio.Event()
        self._abort = asyncio.Event()
        self._land_requested = False
        self._stop_loop = False
        self._loop_task: asyncio.Task | None = None
        self.rejected_commands = 0
        self.abort_reason: str | None = None
        self.result: dict[str, Any] | None = None
        self.error: str | None = None
        self.backstops: dict[str, Any] = {}
        self._external_error: DgfMavError | None = None

    @property
    def sessions(self) -> list[VehicleSession]:
        return self.fleet.sessions

    @property
    def mission_t(self) -> float:
        """DGF game time in mission seconds (0 before the DGF phase; stops while paused)."""
        return self._mission_t

    @property
    def envelope(self) -> SafetyEnvelope | None:
        return self.cycle.envelope

    # ---- operator API ------------------------------------------------------------------------
    def command(self, name: str) -> bool:
        """Operator command by name (MQTT, web view); unknown names are rejected and counted."""
        key = str(name).strip().lower()
        if key not in OPERATOR_COMMANDS:
            self.rejected_commands += 1
            self.event("command_rejected", command=str(name)[:64])
            return False
        self.event("command", command=key)
        getattr(self, key)()
        return True

    def abort(self, reason: str = "operator") -> None:
        """Safe stop: every vehicle out of OFFBOARD into Hold, at rest; then the record."""
        if not self._abort.is_set():
            self.abort_reason = reason
            self.event("abort", reason=reason)
            self._abort.set()

    def pause(self) -> None:
        """Hold where each vehicle comes to rest (position hold in OFFBOARD); the game's clock stops.

        Why not where it was: a vehicle paused at cruise overshoots that point by its stopping
        distance and then flew back to it (the mock's PX4, 1.2 m in under 2 mission seconds
        after it looked at rest); stopping ahead holds the same ground without the return."""
        if not self.paused:
            snap = self.table.snapshot()
            self._hold_at = stopping_points(snap.ned[:, :2], snap.vel[:, :2], getattr(self.controller, "braking", None))
            self.paused = True
            self._paused_since = self.clock.now()
            self.event("pause")

    def resume(self) -> None:
        if self.paused:
            self.paused = False
            if self._paused_since is not None:
                self._paused_total += self.clock.now() - self._paused_since
            self._paused_since = None
            self.event("resume")

    def land(self) -> None:
        """End the flight now: hold, then land and disarm."""
        self._land_requested = True
        self.event("land_requested")
        self._dgf_done.set()

    def attach(self, name: str, coro: Awaitable[Any]) -> None:
        """Run ``coro`` (a command pump, a watcher) under this flight's supervision from
        :meth:`run` on: if it raises, the flight makes its safe stop and fails with exit 4."""
        self._attached.append((name, coro))

    def fail(self, error: DgfMavError) -> None:
        """End the flight for a reason from outside it (a child process died): safe stop, then
        :meth:`run` raises ``error`` (its exit code)."""
        if self._external_error is None:
            self._external_error = error
            self.error = str(error)
            self.abort(str(error)[:200])

    def event(self, kind: str, *, t: float | None = None, **data: Any) -> None:
        self.events.emit(kind, t=t, **data)

    def _link_event(self, kind: str, data: dict[str, Any]) -> None:
        self.event(kind, **data)

    # ---- the flight --------------------------------------------------------------------------
    @property
    def game_started(self) -> bool:
        """Whether the DGF phase was ever entered (it stays true through hold and landing)."""
        return self._dgf_start is not None

    async def run(self) -> dict[str, Any]:
        loop = asyncio.get_running_loop()
        previous_handler = loop.get_exception_handler()
        loop.set_exception_handler(self.supervisor.loop_exception)
        started = time.perf_counter()
        sup = self.supervisor
        link_error: DgfMavError | None = None
        try:
            if self.out_dir is not None:
                self.record = RecordWriter(self.out_dir, self.mission, self.n, hole_names=self.controller.hole_names)
                self.events.record = self.record
                self.tlog = TlogWriter(self.out_dir / "flight.tlog")
            await self._open()
            beat = max(2.0, 5.0 / self.opt.time_scale)  # wall s: 1 Hz mission tasks, generous
            sup.spawn(self.fleet.heartbeats(lambda: sup.beat("gcs-heartbeat")), "gcs-heartbeat", forever=True,
                      beat_limit_s=beat)
            sup.spawn(self.fleet.timesync(lambda: sup.beat("timesync")), "timesync", forever=True, beat_limit_s=beat)
            sup.spawn(sup.watch(on_late=lambda gap: watchdog_tick(self, gap)), "watchdog", forever=True)
            while self._attached:
                name, coro = self._attached.pop(0)
                sup.spawn(coro, name)
            main = asyncio.create_task(self._mission(), name="mission")
            aborted = asyncio.create_task(self._abort.wait(), name="abort-wait")
            await asyncio.wait({main, aborted}, return_when=asyncio.FIRST_COMPLETED)
            aborted.cancel()
            if not main.done():
                main.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await main
            elif main.exception() is not None:
                exc = main.exception()
                if isinstance(exc, DgfMavError):
                    link_error = exc
                    self.error = str(exc)
                else:
                    sup.fail("mission", exc)
            if link_error is not None or self._abort.is_set():
                await safe_stop(self)
        finally:
            self._stop_loop = True
            for _, coro in self._attached:  # never started (the flight failed before)
                getattr(coro, "close", lambda: None)()
            await sup.stop()
            loop.set_exception_handler(previous_handler)
            self.result = finish(self, time.perf_counter() - started)
            self.events.notify({"t": round(self._mission_t, 4), "kind": "end", "metrics": self.result})
        if sup.failure is not None:
            where = f"; record: {self.out_dir}/" if self.out_dir is not None else ""
            raise InternalError(f"{sup.failure.message}; the vehicles were stopped (Hold){where}") \
                from sup.failure.error
        if link_error is not None or self._external_error is not None:
            raise self._external_error or link_error
        return self.result

    async def _open(self) -> None:
        tlog = GuardedTlog(self.tlog, self.supervisor.fail) if self.tlog is not None else None
        for i, ep in enumerate(self.endpoints):
            self.fleet.sessions.append(VehicleSession(
                i, ep, transport=self.transport, table=self.table, clock=self.clock, frame=self.frame,
                signing=self.opt.signing, sysid=self.opt.sysid, compid=self.opt.compid, tlog=tlog,
                retry=self.opt.retry, position_hz=self.opt.position_hz, on_event=self._link_event,
                truth=self.truth))
            self.fleet.sessions[-1].rx_taps.extend(make(i) for make in self._rx_taps)
            self.fleet.sessions[-1].max_speed = self.mission.control.max_speed  # ArduPilot's velocity lead stays under it
        await self.fleet.open()

    async def _mission(self) -> None:
        self.phase = "ready"
        await wait_ready(self.fleet, timeout_s=self.opt.ready_timeout_s, spawn=self.supervisor.spawn, emit=self.event,
                         progress=self.outputs.ready_progress)
        for s in self.sessions:
            s.freeze_origin()
        dialects = [s.dialect.name if s.dialect else None for s in self.sessions]
        bind_profiles(self.predictor, dialects)
        bind_braking(self.controller, self.predictor, dialects, max_accel=self.mission.control.max_accel,
                     max_speed=self.mission.control.max_speed)
        await audit_backstops(self)
        self.phase = "arming"
        roster = self.roster
        # PX4 wants the stream before OFFBOARD; ArduPilot gets none until it has climbed.
        roster.streaming[:] = [s.dialect is None or s.dialect.setpoints_before_offboard for s in self.sessions]
        self._loop_task = self.supervisor.spawn(self._loop(), "control-loop", forever=True,
                                                beat_limit_s=max(2.0, 20 * self.period_wall))
        if roster.streaming.any():
            await self.clock.sleep(self.opt.offboard_warmup_s)
        await self.fleet.all(lambda s: phases.enter_offboard(self, s), "entering OFFBOARD")
        await self.fleet.all(lambda s: phases.arm(self, s), "arming")
        roster.in_flight[:] = True
        self.event("armed", n=self.n)
        takeoff = [s for s in self.sessions if s.dialect and s.dialect.needs_takeoff_command]
        if takeoff:
            await self.fleet.all(lambda s: s.takeoff(phases.takeoff_altitude(self, s)), "taking off", takeoff)
        await phases.climb(self)
        roster.streaming |= ~roster.excluded  # from here on every vehicle is flown by setpoints
        await self._fly_dgf()
        await phases.hold_all(self)
        if self.opt.land or self._land_requested:
            await phases.land_all(self)

    async def _fly_dgf(self) -> None:
        if self._land_requested:
            return
        self._dgf_start = self.clock.now()
        self._paused_total = 0.0
        if self.paused:
            self._paused_since = self._dgf_start
        self.phase = "dgf"
        self.event("start", n=self.n, predictor=self.predictor.name)
        await self._dgf_done.wait()

    # ---- the control loop --------------------------------------------------------------------
    async def _loop(self) -> None:
        ticker = Ticker(self.period_wall, self.stats)
        self.stats.started = time.monotonic()
        self.stall.reset()
        skipped = self.stats.skipped  # lost periods are counted by the ticker, before it yields
        async for late in ticker:
            if self._stop_loop:
                return
            start = time.monotonic()
            self.supervisor.beat("control-loop")
            self._cycle()
            run = time.monotonic() - start
            self.stats.cycle(late, run)
            self.overload.period(late + run > self.period_wall, self.stats.skipped - skipped,
                                 judged=self.phase in ("climb", "dgf") and bool(self.roster.streaming.any()))
            skipped = self.stats.skipped

    def _cycle(self) -> None:
        roster = self.roster
        self.stall.check()
        now = self.clock.now()
        snap = self.table.snapshot()
        t_eff = now + self.fleet.uplink_estimate(now)
        age = now - snap.arrival_t
        fresh = age <= self.mission.safety.stale_after_s
        went_stale = roster.watch(self.sessions, fresh, age, judge_modes=self.phase in ("climb", "dgf"))
        # Both are held where they are (the others treat them as obstacles) rather than left to
        # fly on or to the offboard-loss failsafe, which on PX4 descends through the swarm. Unheard
        # is not unhearing: a vehicle whose downlink died still takes a mode change.
        held = [(i, "stale") for i in (went_stale if self.phase in ("climb", "dgf") else ())]
        held += [(i, "battery") for i in roster.low_battery(self.sessions, self.mission.safety.min_battery_pct)]
        for i, why in held:
            self.supervisor.spawn(quietly(self.sessions[i].set_mode(Mode.HOLD)), f"{why}-hold {i}")
        active = roster.active
        t_game = now - self._dgf_start - self._paused_total if self._dgf_start is not None else 0.0
        result = self.cycle.step(CycleInput(
            phase=self.phase, paused=self.paused, ned=snap.ned, vel=snap.vel, sample_t=snap.sample_t,
            t_effect=t_eff, t_game=t_game, active=active, in_flight=roster.in_flight, anchor=self.anchor,
            hold_at=self._hold_at))
        for ev in result.events:
            ev = dict(ev)
            self.event(ev.pop("kind"), **ev)
        if result.out is not None:
            after_game_step(self, t_game, snap.ned, snap.vel, result.out, active)
        if not self.stall.stalled:  # after a stall nothing is sent again: the failsafe has them
            vl, al = result.v_sp.tolist(), result.a_ff.tolist()
            sessions = self.sessions
            for i in np.flatnonzero(roster.streaming & active):
                sessions[i].send_setpoint(vl[i], al[i])
        self.cycle.sent(t_eff, result)
        self.stats.ages(now - snap.sample_t[active & fresh])
        self.outputs.publish(snap.ned, snap.vel, fresh, now - snap.sample_t)
