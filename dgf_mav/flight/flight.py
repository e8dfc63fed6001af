"""The ground controller's script: connect, arm, climb, fly DGF through the wall, hold, stop safely.

One :class:`Flight` owns a :class:`~dgf_mav.flight.fleet.Fleet` of vehicle sessions and one
control loop. The loop runs from the moment setpoints must stream (before OFFBOARD) to the safe
stop, at ``dt / time_scale`` wall seconds on absolute deadlines; each cycle is
:class:`~dgf_mav.flight.cycle.ControlCycle` (snapshot → predict → core → guidance → envelope)
followed by the I/O this module owns: setpoints out, record, metrics, observers.

The phases (``connect → ready → arming → climb → dgf → hold [→ land]``) are plain awaits in
:meth:`Flight._mission`; the operator API (:meth:`abort`, :meth:`pause`, :meth:`resume`,
:meth:`land`, :meth:`command`) only flips flags the loop and the phases look at, so it can
be called from a signal handler, an MQTT message or the web view alike.

Fail closed: a cycle that ends more than ``stall_limit_s`` (mission time) after its deadline
sends nothing, so a stalled controller stops the stream and the autopilot's offboard-loss
failsafe takes over, instead of flying the swarm on stale decisions.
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
from dgf_mav.errors import CommandError, LinkError
from dgf_mav.flight.cycle import ControlCycle, CycleInput
from dgf_mav.flight.events import EventLog
from dgf_mav.flight.fleet import Fleet
from dgf_mav.flight.guidance import Guidance, Limits
from dgf_mav.flight.options import OPERATOR_COMMANDS, FlightOptions, Observer
from dgf_mav.flight.predictor import bind_profiles, make_predictor, predictor_summary
from dgf_mav.flight import phases
from dgf_mav.flight.readiness import wait_ready
from dgf_mav.flight.roster import Roster
from dgf_mav.flight.safety import SafetyEnvelope
from dgf_mav.flight.scheduler import LoopStats, Ticker
from dgf_mav.flight.snapshot import status_dict, swarm_snapshot
from dgf_mav.flight.status import StatusView
from dgf_mav.link.clock import ScaledClock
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

__all__ = ["Flight", "FlightOptions", "Observer"]


class Flight:
    """One flight of one swarm. ``await flight.run()`` returns the metrics dict."""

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
        self.controller = make_controller(mission, algo=options.algo, n=n)
        self.predictor = make_predictor(options.predictor, tau=options.tau,
                                        a_max=min(options.vehicle_accel, mission.control.max_accel),
                                        response=mission.vehicle.response)
        c, s = mission.control, mission.safety
        guidance = Guidance(Limits(dt=c.dt, max_speed=c.max_speed, max_accel=c.max_accel,
                                   altitude=mission.swarm.altitude, min_altitude=s.min_altitude,
                                   max_altitude=s.max_altitude), response=self.predictor)
        self.cycle = ControlCycle(self.controller, self.predictor, guidance, n)
        self.metrics = MetricsAccumulator(mission, n)
        self.truth = TruthTable(n, self.frame)  # simulator truth (SITL only): scored, never flown on
        self.truth_scorer = TruthScorer(mission, n, self.truth, self.out_dir)
        self.period_wall = c.dt / options.time_scale
        self.stats = LoopStats(self.period_wall, options.time_scale)
        self.events = EventLog(mission_t=lambda: self._mission_t, flight_t=self.clock.now, status=self.status,
                               observer=observer)
        self.roster = Roster(n, self.event)
        self.fleet = Fleet([], self.clock)
        self._rx_taps = list(rx_taps)  # per vehicle index: who else sees its datagrams (GCS mirror, loss meter)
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
        self._done_since: float | None = None
        self._out = None
        self._dgf_done = asyncio.Event()
        self._abort = asyncio.Event()
        self._land_requested = False
        self._stop_loop = False
        self._stalled = False
        self._next_state = 0.0
        self._next_status = 0.0
        self.rejected_commands = 0
        self.abort_reason: str | None = None
        self.result: dict[str, Any] | None = None
        self.error: str | None = None
        self._tasks: list[asyncio.Task] = []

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
        """Hold in place (zero velocity in OFFBOARD); the game's clock stops."""
        if not self.paused:
            self._hold_at = self.table.snapshot().ned[:, :2].copy()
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

    def event(self, kind: str, *, t: float | None = None, **data: Any) -> None:
        self.events.emit(kind, t=t, **data)

    def _link_event(self, kind: str, data: dict[str, Any]) -> None:
        self.event(kind, **data)

    # ---- the flight --------------------------------------------------------------------------
    async def run(self) -> dict[str, Any]:
        if self.out_dir is not None:
            self.record = RecordWriter(self.out_dir, self.mission, self.n, hole_names=self.controller.hole_names)
            self.events.record = self.record
            self.tlog = TlogWriter(self.out_dir / "flight.tlog")
        started = time.perf_counter()
        main: asyncio.Task | None = None
        try:
            await self._open()
            self._spawn(self.fleet.heartbeats(), "gcs-heartbeat")
            self._spawn(self.fleet.timesync(), "timesync")
            main = asyncio.create_task(self._mission(), name="mission")
            aborted = asyncio.create_task(self._abort.wait(), name="abort-wait")
            await asyncio.wait({main, aborted}, return_when=asyncio.FIRST_COMPLETED)
            aborted.cancel()
            if not main.done():
                main.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await main
                await self._safe_stop()
            else:
                try:
                    main.result()
                except (LinkError, CommandError):
                    await self._safe_stop()
                    raise
        except asyncio.CancelledError:
            if main is not None:
                main.cancel()
            raise
        except LinkError as err:
            self.error = str(err)
            raise
        finally:
            self._stop_loop = True
            for task in self._tasks:
                task.cancel()
            for task in self._tasks:
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await task
            self.result = self._finish(time.perf_counter() - started)
            self.events.notify({"t": round(self._mission_t, 4), "kind": "end", "metrics": self.result})
        return self.result

    async def _open(self) -> None:
        for i, ep in enumerate(self.endpoints):
            self.fleet.sessions.append(VehicleSession(
                i, ep, transport=self.transport, table=self.table, clock=self.clock, frame=self.frame,
                signing=self.opt.signing, sysid=self.opt.sysid, compid=self.opt.compid, tlog=self.tlog,
                retry=self.opt.retry, position_hz=self.opt.position_hz, on_event=self._link_event,
                truth=self.truth))
            self.fleet.sessions[-1].rx_taps.extend(make(i) for make in self._rx_taps)
        await self.fleet.open()

    def _spawn(self, coro: Awaitable[Any], name: str) -> asyncio.Task:
        task = asyncio.ensure_future(coro)
        task.set_name(name)
        self._tasks.append(task)
        return task

    async def _mission(self) -> None:
        self.phase = "ready"
        await wait_ready(self.fleet, timeout_s=self.opt.ready_timeout_s, spawn=self._spawn, emit=self.event,
                         progress=lambda ready, n: self._status_update({"phase": "ready", "ready": ready, "n": n},
                                                                       force=False))
        for s in self.sessions:
            s.freeze_origin()
        bind_profiles(self.predictor, [s.dialect.name if s.dialect else None for s in self.sessions])
        self.phase = "arming"
        roster = self.roster
        # PX4 wants the stream before OFFBOARD; ArduPilot gets none until it has climbed.
        roster.streaming[:] = [s.dialect is None or s.dialect.setpoints_before_offboard for s in self.sessions]
        self._spawn(self._loop(), "control-loop")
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

    # ---- phases ------------------------------------------------------------------------------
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

    async def _safe_stop(self) -> None:
        """Abort path: everyone airborne gets zero velocity until it acks Hold."""
        if not self.roster.in_flight.any():
            self.roster.streaming[:] = False
            return
        self.paused = True
        self._dgf_done.set()
        await phases.hold_all(self)
        if self._land_requested:
            await phases.land_all(self)

    # ---- the control loop --------------------------------------------------------------------
    async def _loop(self) -> None:
        ticker = Ticker(self.period_wall, self.stats)
        self.stats.started = time.monotonic()
        async for late in ticker:
            if self._stop_loop:
                return
            start = time.monotonic()
            self._cycle(ticker.deadline)
            self.stats.cycle(late, time.monotonic() - start)

    def _cycle(self, deadline_wall: float) -> None:
        now = self.clock.now()
        snap = self.table.snapshot()
        t_eff = now + self.fleet.uplink_estimate(now)
        roster = self.roster
        age = now - snap.arrival_t
        fresh = age <= self.mission.safety.stale_after_s
        roster.watch(self.sessions, fresh, age, judge_modes=self.phase in ("climb", "dgf"))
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
            self._after_dgf_step(t_game, snap.ned, snap.vel, result.out, active)
        late = (time.monotonic() - deadline_wall) * self.clock.scale
        if late > self.opt.stall_limit_s:
            self.stats.stalls += 1
            if not self._stalled:
                self.event("stall", late_s=round(late, 3))
            self._stalled = True
        else:
            self._stalled = False
            send = np.flatnonzero(roster.streaming & active)
            vl, al = result.v_sp.tolist(), result.a_ff.tolist()
            sessions = self.sessions
            for i in send:
                sessions[i].send_setpoint(vl[i], al[i])
        self.cycle.sent(t_eff, result)
        self.stats.ages(now - snap.sample_t[active & fresh])
        self._publish(snap.ned, snap.vel, fresh, now - snap.sample_t)

    def _after_dgf_step(self, t: float, ned: np.ndarray, vel: np.ndarray, out, active: np.ndarray) -> None:
        """Record, judge and decide the end of the DGF phase from the core's output."""
        self._mission_t = t
        self._out = out
        q_meas = ned[:, :2]
        self.metrics.update(t, q_meas, out.state, out.hole, out.through, p=vel[:, :2])
        self.truth_scorer.update(t, self.clock.now())
        if self.record is not None:
            self.record.append(t, q_meas, vel[:, :2], -ned[:, 2], out.state, out.hole, out.through,
                               out.u_alpha, out.u_beta, out.u_gamma)
        for ev in out.events:
            ev = dict(ev)
            kind = ev.pop("kind")
            self.event(kind, t=ev.pop("t", t), **ev)
        through = out.through | ~active
        if active.any() and through.all():
            self._done_since = t if self._done_since is None else self._done_since
            if t - self._done_since >= self.opt.settle_s:
                self._finish_dgf("all through")
        else:
            self._done_since = None
        if not active.any():
            self._finish_dgf("no active vehicles")
        elif t >= self.mission.control.duration_s:
            self._finish_dgf("duration")

    def _finish_dgf(self, why: str) -> None:
        if not self._dgf_done.is_set():
            self.event("dgf_end", reason=why)
            self._dgf_done.set()

    # ---- outputs -----------------------------------------------------------------------------
    def _publish(self, ned: np.ndarray, vel: np.ndarray, fresh: np.ndarray, ages: np.ndarray) -> None:
        wall = time.monotonic()
        if wall >= self._next_status:
            self._status_update(self._status(), force=True)
        if self.events.observer is None or wall < self._next_state:
            return
        self._next_state = wall + 1.0 / self.opt.state_rate_hz
        self.events.state(swarm_snapshot(
            t=self._mission_t, phase=self.phase, paused=self.paused, ned=ned, vel=vel, fresh=fresh,
            excluded=self.roster.excluded, out=self._out, hole_names=self.controller.hole_names, ages=ages))

    def _status(self) -> dict[str, Any]:
        loop = ({"rate_hz": 1.0 / self.mission.control.dt, "overruns": self.stats.overruns, **self.stats.recent()}
                if self.stats.cycles else None)
        return status_dict(phase=self.phase, paused=self.paused, n=self.n, t=self._mission_t, out=self._out,
                           hole_names=self.controller.hole_names, excluded=int(self.roster.excluded.sum()), loop=loop)

    def _status_update(self, status: dict[str, Any], *, force: bool) -> None:
        wall = time.monotonic()
        if force or wall >= self._next_status:
            self._next_status = wall + 0.25
            self.status.update(status)

    def _finish(self, wall_time: float) -> dict[str, Any]:
        link = self.fleet.link_summary(tlog_frames=self.tlog.frames if self.tlog else 0)
        extra = dict(mission=self.mission.name, algo=self.opt.algo, predictor=predictor_summary(self.predictor),
                     time_scale=self.opt.time_scale, dt=self.mission.control.dt, wall_time_s=round(wall_time, 3),
                     loop=self.stats.summary(), link=link, excluded=self.roster.summary(),
                     aborted=self.abort_reason, error=self.error, rejected_commands=self.rejected_commands,
                     observer_errors=self.events.observer_errors, phase_reached=self.phase,
                     safety=dict(self.envelope.counts) if self.envelope is not None else {})
        result = self.truth_scorer.apply(self.metrics.result(**extra))  # success on truth where there is one
        if self.abort_reason is not None or self.error is not None:
            result["success"] = False
        with contextlib.suppress(Exception):
            if self.record is not None:
                for ev in self.metrics.crash_events:
                    self.record.event(ev["t"], "wall_contact" if ev["kind"] == "contact" else "wall_crash",
                                      **{k: v for k, v in ev.items() if k not in ("kind", "t")})
                self.record.close(result)
        with contextlib.suppress(Exception):
            self.truth_scorer.close()
        with contextlib.suppress(Exception):
            if self.tlog is not None:
                self.tlog.close()
        self.fleet.close()
        return result
