"""The ground controller: connect, arm, climb, fly DGF through the wall, hold, stop safely.

One :class:`Flight` owns N :class:`~dgf_mav.link.session.VehicleSession` and one control loop.
The loop runs from the moment setpoints must stream (before OFFBOARD) to the safe stop, at
``dt / time_scale`` wall seconds on absolute deadlines, and each cycle does the same thing:

    telemetry table → mission frame → predictor (to the instant the setpoint takes effect)
    → phase guidance (zero / climb / DGF core / hold) → setpoints out → record and metrics

The phases (``connect → ready → arming → climb → dgf → hold [→ land]``) are plain awaits in
:meth:`Flight._mission`; the operator API (:meth:`abort`, :meth:`pause`, :meth:`resume`,
:meth:`land`, :meth:`command`) only flips flags the loop and the phases look at, so it can
be called from a signal handler or an MQTT message alike.

Fail closed: a cycle that ends more than ``stall_limit_s`` (mission time) after its deadline
sends nothing, so a stalled controller stops the stream and PX4's offboard-loss failsafe takes
over, instead of flying the swarm on stale decisions.
"""
from __future__ import annotations

import asyncio
import contextlib
import statistics
import time
from collections.abc import Awaitable, Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from dgf_mav.errors import LinkError
from dgf_mav.flight.guidance import Guidance, Limits
from dgf_mav.flight.safety import EnvelopeConfig, SafetyEnvelope, mission_fence
from dgf_mav.flight.scheduler import LoopStats, Ticker
from dgf_mav.flight.status import STATE_NAMES, StatusView
from dgf_mav.link.clock import ScaledClock
from dgf_mav.link.codec import DISABLED, SigningConfig
from dgf_mav.link.commands import CommandError, RetryPolicy
from dgf_mav.link.dialects import Mode
from dgf_mav.link.frames import Geodetic, MissionFrame
from dgf_mav.flight.predictor import make_predictor
from dgf_mav.link.session import VehicleSession
from dgf_mav.link.telemetry import TelemetryTable
from dgf_mav.link.tlog import TlogWriter
from dgf_mav.link.transport import NetworkTransport, Transport
from dgf_mav.link.urls import Endpoint
from dgf_mav.analysis.metrics import MetricsAccumulator
from dgf_mav.mission import Mission
from dgf_mav.record import RecordWriter
from dgf_mav.mission.scenario import make_controller

M = mavlink
COMMANDS = ("pause", "resume", "abort", "land")


class Observer(Protocol):
    """What the MQTT bridge (or a test) implements to watch a flight; both calls must not block."""

    def on_state(self, snapshot: dict[str, Any]) -> None: ...

    def on_event(self, event: dict[str, Any]) -> None: ...


@dataclass(frozen=True)
class FlightOptions:
    time_scale: float = 1.0
    predictor: str = "model"  # model (velocity lag, Smith-style) | cv | none (--no-predict)
    tau: float = 0.2  # vehicle velocity time constant assumed by the model predictor, s
    vehicle_accel: float = 5.0  # vehicle acceleration limit assumed by the predictor, m/s²
    algo: str = "dgf"
    sysid: int = 255
    compid: int = 190
    signing: SigningConfig = DISABLED
    ready_timeout_s: float = 30.0  # wall seconds: how long to wait for every vehicle
    land: bool = False
    position_hz: float = 50.0
    stall_limit_s: float = 0.3  # mission s: a cycle this late sends nothing (fail closed)
    settle_s: float = 10.0  # mission s after all are through before the flight ends
    offboard_warmup_s: float = 1.2  # mission s of setpoints before OFFBOARD (PX4 wants > 1 s)
    climb_tolerance_m: float = 0.5
    climb_timeout_s: float = 60.0  # mission s
    land_timeout_s: float = 90.0  # mission s
    state_rate_hz: float = 10.0  # observer snapshots, wall Hz
    retry: RetryPolicy = field(default_factory=RetryPolicy)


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
    ) -> None:
        if len(endpoints) != mission.swarm.count:
            mission = mission.with_overrides(**{"swarm.count": len(endpoints)})
        self.mission = mission
        self.endpoints = endpoints
        self.n = n = len(endpoints)
        self.opt = options
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self.transport = transport or NetworkTransport()
        self.observer = observer
        self.status = status or StatusView(quiet=True)
        self.clock = ScaledClock(options.time_scale)
        o = mission.origin
        self.frame = MissionFrame(Geodetic(o.lat, o.lon, o.alt))
        self.table = TelemetryTable(n)
        self.controller = make_controller(mission, algo=options.algo, n=n)
        self.predictor = make_predictor(options.predictor, tau=options.tau,
                                        a_max=min(options.vehicle_accel, mission.control.max_accel))
        c, s = mission.control, mission.safety
        self.guidance = Guidance(Limits(dt=c.dt, max_speed=c.max_speed, max_accel=c.max_accel,
                                        altitude=mission.swarm.altitude, min_altitude=s.min_altitude,
                                        max_altitude=s.max_altitude))
        self.metrics = MetricsAccumulator(mission, n)
        self.envelope: SafetyEnvelope | None = None  # built at climb-out, from where the vehicles are
        self.period_wall = c.dt / options.time_scale
        self.stats = LoopStats(self.period_wall, options.time_scale)
        self.sessions: list[VehicleSession] = []
        self.record: RecordWriter | None = None
        self.tlog: TlogWriter | None = None
        # flight state, read by the loop every cycle
        self.phase = "connect"
        self.paused = False
        self.streaming = np.zeros(n, dtype=bool)  # vehicles we send setpoints to
        self.in_flight = np.zeros(n, dtype=bool)  # armed by us
        self.excluded = np.zeros(n, dtype=bool)  # out of the game: stale, failsafe, rebooted
        self.exclude_reason: list[str | None] = [None] * n
        self._reported_back = np.zeros(n, dtype=bool)
        self._anchor = np.zeros((n, 2))  # climb-out: hold the spawn points
        self._hold_at = np.zeros((n, 2))  # pause: hold where each vehicle was
        self._dgf_start: float | None = None
        self._paused_total = 0.0
        self._paused_since: float | None = None
        self._mission_t = 0.0
        self._done_since: float | None = None
        self._out = None
        self._mode_ack_heartbeats = [0] * n
        self._dgf_done = asyncio.Event()
        self._abort = asyncio.Event()
        self._land_requested = False
        self._stop_loop = False
        self._stalled = False
        self._next_state = 0.0
        self._next_status = 0.0
        self._uplink = 0.0
        self._next_uplink = 0.0
        self.rejected_commands = 0
        self.abort_reason: str | None = None
        self.result: dict[str, Any] | None = None
        self.error: str | None = None
        self._tasks: list[asyncio.Task] = []

    # ---- operator API ------------------------------------------------------------------------
    def command(self, name: str) -> bool:
        """Operator command by name (MQTT ``cmd`` topic); unknown names are rejected and counted."""
        action = {"pause": self.pause, "resume": self.resume, "abort": self.abort, "land": self.land}.get(
            str(name).strip().lower())
        if action is None:
            self.rejected_commands += 1
            self._event("command_rejected", command=str(name)[:64])
            return False
        self._event("command", command=name)
        action()
        return True

    def abort(self, reason: str = "operator") -> None:
        """Safe stop: every vehicle out of OFFBOARD into Hold, at rest; then the record."""
        if not self._abort.is_set():
            self.abort_reason = reason
            self._event("abort", reason=reason)
            self._abort.set()

    def pause(self) -> None:
        """Hold in place (zero velocity in OFFBOARD); the game's clock stops."""
        if not self.paused:
            self._hold_at = self.table.snapshot().ned[:, :2].copy()
            self.paused = True
            self._paused_since = self.clock.now()
            self._event("pause")

    def resume(self) -> None:
        if self.paused:
            self.paused = False
            if self._paused_since is not None:
                self._paused_total += self.clock.now() - self._paused_since
            self._paused_since = None
            self._event("resume")

    def land(self) -> None:
        """End the flight now: hold, then land and disarm."""
        self._land_requested = True
        self._event("land_requested")
        self._dgf_done.set()

    # ---- events ------------------------------------------------------------------------------
    def _event(self, kind: str, *, t: float | None = None, **data: Any) -> None:
        t = self._mission_t if t is None else t
        event = {"t": round(float(t), 4), "kind": kind, "flight_t": round(self.clock.now(), 3), **data}
        if self.record is not None and not self.record.closed:
            self.record.event(t, kind, **{k: v for k, v in event.items() if k not in ("t", "kind")})
        if self.observer is not None:
            with contextlib.suppress(Exception):
                self.observer.on_event(event)
        if kind in _LOUD:
            detail = " ".join(f"{k}={v}" for k, v in data.items())
            self.status.log(f"[{self.clock.now():7.1f}s] {kind} {detail}".rstrip(), warning=kind in _WARN)

    def _link_event(self, kind: str, data: dict[str, Any]) -> None:
        self._event(kind, **data)

    # ---- the flight --------------------------------------------------------------------------
    async def run(self) -> dict[str, Any]:
        if self.out_dir is not None:
            self.record = RecordWriter(self.out_dir, self.mission, self.n, hole_names=self.controller.hole_names)
            self.tlog = TlogWriter(self.out_dir / "flight.tlog")
        started = time.perf_counter()
        main: asyncio.Task | None = None
        try:
            await self._open()
            self._spawn(self._heartbeats(), "gcs-heartbeat")
            self._spawn(self._timesync(), "timesync")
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
            if self.observer is not None:
                with contextlib.suppress(Exception):
                    self.observer.on_event({"t": round(self._mission_t, 4), "kind": "end", "metrics": self.result})
        return self.result

    async def _open(self) -> None:
        for i, ep in enumerate(self.endpoints):
            session = VehicleSession(
                i, ep, transport=self.transport, table=self.table, clock=self.clock, frame=self.frame,
                signing=self.opt.signing, sysid=self.opt.sysid, compid=self.opt.compid, tlog=self.tlog,
                retry=self.opt.retry, position_hz=self.opt.position_hz, on_event=self._link_event)
            self.sessions.append(session)
            await session.open()

    def _spawn(self, coro: Awaitable[Any], name: str) -> asyncio.Task:
        task = asyncio.ensure_future(coro)
        task.set_name(name)
        self._tasks.append(task)
        return task

    async def _mission(self) -> None:
        await self._wait_ready()
        for s in self.sessions:
            s.freeze_origin()
        self.phase = "arming"
        # PX4 wants the stream before OFFBOARD; ArduPilot gets none until it has climbed.
        self.streaming[:] = [s.dialect is None or s.dialect.setpoints_before_offboard for s in self.sessions]
        self._spawn(self._loop(), "control-loop")
        if self.streaming.any():
            await self.clock.sleep(self.opt.offboard_warmup_s)
        await self._all(lambda s: self._enter_offboard(s), "entering OFFBOARD")
        await self._all(lambda s: self._arm(s), "arming")
        self.in_flight[:] = True
        self._event("armed", n=self.n)
        takeoff = [s for s in self.sessions if s.dialect and s.dialect.needs_takeoff_command]
        if takeoff:
            await self._all(lambda s: s.takeoff(self._takeoff_altitude(s)), "taking off", takeoff)
        await self._climb()
        self.streaming |= ~self.excluded  # from here on every vehicle is flown by setpoints
        await self._fly_dgf()
        await self._hold_all()
        if self.opt.land or self._land_requested:
            await self._land_all()

    async def _enter_offboard(self, s: VehicleSession) -> None:
        if s.dialect is not None and s.dialect.retry_offboard:
            await self._retry_refused(s, lambda: s.set_mode(Mode.OFFBOARD), "offboard_refused")
        else:
            await s.set_mode(Mode.OFFBOARD)
        self._mode_ack_heartbeats[s.index] = s.heartbeats

    async def _retry_refused(self, s: VehicleSession, send: Callable[[], Awaitable[Any]], kind: str) -> None:
        """Ask again while the vehicle refuses (ArduCopter's GUIDED before its position estimate
        is good), up to the ready timeout; silence (no ack) is not retried here: the command
        sender already did."""
        deadline = time.monotonic() + self.opt.ready_timeout_s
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
                    self._event(kind, uav=s.index, error=str(err))
            await self.clock.sleep(1.0)

    def _takeoff_altitude(self, s: VehicleSession) -> float:
        """NAV_TAKEOFF altitude for ``s``: ArduCopter takes metres above its home (where it
        armed), the mission holds metres above the mission origin."""
        i = s.index
        ground = -float(self.table.local[i, 2] + self.table.offset[i, 2])
        return max(1.0, self.mission.swarm.altitude - ground)

    async def _arm(self, s: VehicleSession) -> None:
        await s.arm(True)
        # Heartbeats already on their way still say "disarmed": judge the mode only on later ones.
        self._mode_ack_heartbeats[s.index] = s.heartbeats
        # Climb out at once: on a lossy link the last arm ack can take many seconds, and PX4
        # disarms a vehicle that has not taken off within COM_DISARM_PRFLT (10 s).
        i = s.index
        self._anchor[i] = self.table.local[i, :2] + self.table.offset[i, :2]
        self.in_flight[i] = True

    async def _all(self, action: Callable[[VehicleSession], Awaitable[Any]], what: str,
                   sessions: Iterable[VehicleSession] | None = None) -> None:
        sessions = list(self.sessions if sessions is None else sessions)
        results = await asyncio.gather(*(action(s) for s in sessions), return_exceptions=True)
        failed = [(s, r) for s, r in zip(sessions, results) if isinstance(r, BaseException)]
        if failed:
            first = failed[0][1]
            more = f" (and {len(failed) - 1} more)" if len(failed) > 1 else ""
            raise LinkError(f"{what} failed: {first}{more}")

    # ---- readiness ---------------------------------------------------------------------------
    async def _wait_ready(self) -> None:
        self.phase = "ready"
        deadline = time.monotonic() + self.opt.ready_timeout_s
        configured: dict[int, asyncio.Task] = {}
        next_origin_request = 0.0
        while True:
            for s in self.sessions:
                if s.target is not None and s.index not in configured:
                    configured[s.index] = self._spawn(self._configure(s), f"configure {s.index}")
            if time.monotonic() >= next_origin_request:
                next_origin_request = time.monotonic() + 1.0
                for s in self.sessions:
                    if s.target is not None and not s.has_origin:
                        self._spawn(self._quietly(s.request_message(M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN)), "origin")
            waiting = {s.index: s.missing() for s in self.sessions}
            for i, task in configured.items():
                if not task.done():
                    waiting[i].append("message rates")
            self._check_sysids()
            ready = sum(1 for w in waiting.values() if not w)
            self._status_update({"phase": "ready", "ready": ready, "n": self.n}, force=False)
            if ready == self.n:
                self._event("ready", n=self.n)
                return
            if time.monotonic() >= deadline:
                raise LinkError(self._not_ready_message(waiting))
            await asyncio.sleep(0.05)

    def _check_sysids(self) -> None:
        """Two links answering with one system id are refused: their commands and telemetry
        would be indistinguishable downstream (a router, a GCS, the tlog), and a copy-pasted
        SYSID parameter is the usual cause, so the operator must fix it before anything flies."""
        seen: dict[tuple[int, int], int] = {}
        for s in self.sessions:
            if s.target is None:
                continue
            other = seen.setdefault(s.target, s.index)
            if other != s.index:
                a, b = self.sessions[other], s
                self._event("sysid_collision", sysid=s.target[0], compid=s.target[1], uavs=[a.index, b.index],
                            urls=[str(a.endpoint), str(b.endpoint)])
                raise LinkError(f"sysid collision: {a.endpoint} and {b.endpoint} both answer as MAVLink system "
                                f"{s.target[0]} (component {s.target[1]}); give every vehicle its own MAV_SYS_ID")

    def _not_ready_message(self, waiting: dict[int, list[str]]) -> str:
        silent = [str(self.endpoints[i]) for i, w in waiting.items() if "heartbeat" in w and not self.sessions[i].has_position]
        t = self.opt.ready_timeout_s
        if silent:
            return f"no MAVLink from {len(silent)} of {self.n} vehicles within {t:g} s: {_short_list(silent)}"
        lacking = [f"{self.endpoints[i]} ({', '.join(w)})" for i, w in waiting.items() if w]
        return f"{len(lacking)} of {self.n} vehicles not ready within {t:g} s: {_short_list(lacking)}"

    async def _configure(self, s: VehicleSession) -> None:
        """Ask for what the loop uses first, then silence the rest; refusals are not fatal."""
        quick = RetryPolicy(timeout=0.3, attempts=3, max_timeout=0.6)
        plan = sorted(s.dialect.streams.items(), key=lambda kv: kv[1] <= 0)
        for msgid, hz in plan:
            interval = -1.0 if hz <= 0 else 1e6 / hz
            with contextlib.suppress(CommandError):
                await s.commands.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, (float(msgid), interval),
                                         target_system=s.target[0], target_component=s.target[1], policy=quick)
        for msgid in (M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, M.MAVLINK_MSG_ID_HOME_POSITION):
            with contextlib.suppress(CommandError):
                await s.commands.command(M.MAV_CMD_REQUEST_MESSAGE, (float(msgid),), target_system=s.target[0],
                                         target_component=s.target[1], policy=quick)

    @staticmethod
    async def _quietly(coro: Awaitable[Any]) -> None:
        with contextlib.suppress(LinkError):
            await coro

    # ---- phases ------------------------------------------------------------------------------
    async def _climb(self) -> None:
        self.envelope = self._make_envelope(self._anchor)
        self.phase = "climb"
        self._event("climb", altitude=self.mission.swarm.altitude)
        deadline = self.clock.now() + self.opt.climb_timeout_s
        target = self.mission.swarm.altitude
        while True:
            alt = -self.table.snapshot().ned[:, 2]
            ok = (np.abs(alt - target) <= self.opt.climb_tolerance_m) | self.excluded
            if ok.all():
                return
            if self.clock.now() > deadline:
                self._event("climb_timeout", below=int((~ok).sum()))
                return
            await asyncio.sleep(0.02)

    def _make_envelope(self, start: np.ndarray) -> SafetyEnvelope:
        m = self.mission
        fence = mission_fence(m, extra_points=start if m.safety.geofence is None else None)
        cfg = EnvelopeConfig(fence=fence, width=m.vehicle.width, min_altitude=m.safety.min_altitude,
                             max_altitude=m.safety.max_altitude, max_speed=m.control.max_speed,
                             max_accel=m.control.max_accel)
        self._event("envelope", fence=[[round(float(x), 2) for x in p] for p in fence],
                    min_altitude=cfg.min_altitude, max_altitude=cfg.max_altitude, horizon_s=cfg.horizon_s)
        return SafetyEnvelope(cfg, self.n)

    async def _fly_dgf(self) -> None:
        if self._land_requested:
            return
        self._dgf_start = self.clock.now()
        self._paused_total = 0.0
        if self.paused:
            self._paused_since = self._dgf_start
        self.phase = "dgf"
        self._event("start", n=self.n, predictor=self.predictor.name)
        await self._dgf_done.wait()

    async def _hold_all(self) -> None:
        """Zero-velocity setpoints until each vehicle acks Hold, then stop streaming to it."""
        self.phase = "hold"

        async def hold(s: VehicleSession) -> None:
            try:
                await s.set_mode(Mode.HOLD)
            except LinkError as err:
                self._event("hold_failed", uav=s.index, error=str(err))
                return
            self.streaming[s.index] = False

        live = [s for s in self.sessions if self.in_flight[s.index] and not self.excluded[s.index]]
        await asyncio.gather(*(hold(s) for s in live))
        # Excluded vehicles that still answer get Hold too: never leave one in OFFBOARD.
        await asyncio.gather(*(self._quietly(s.set_mode(Mode.HOLD)) for s in self.sessions
                               if self.in_flight[s.index] and self.excluded[s.index] and s.mode == Mode.OFFBOARD))
        self._event("hold", vehicles=len(live))

    async def _land_all(self) -> None:
        self.phase = "land"
        targets = [s for s in self.sessions if self.in_flight[s.index] and s.target is not None]
        await asyncio.gather(*(self._quietly(s.set_mode(Mode.LAND)) for s in targets))
        self.streaming[:] = False
        self._event("land", vehicles=len(targets))
        deadline = self.clock.now() + self.opt.land_timeout_s
        while self.clock.now() < deadline:
            if all(s.landed_state == M.MAV_LANDED_STATE_ON_GROUND or not s.armed for s in targets):
                break
            await asyncio.sleep(0.05)
        await asyncio.gather(*(self._quietly(s.arm(False)) for s in targets if s.armed))
        self._event("landed", disarmed=sum(1 for s in targets if not s.armed))

    async def _safe_stop(self) -> None:
        """Abort path: everyone airborne gets zero velocity until it acks Hold."""
        if not self.in_flight.any():
            self.streaming[:] = False
            return
        self.paused = True
        self._dgf_done.set()
        await self._hold_all()
        if self._land_requested:
            await self._land_all()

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
        t_eff = now + self._uplink_estimate(now)
        ned = snap.ned
        q_pred, v_pred = self.predictor.predict(ned, snap.vel, snap.sample_t, t_eff)
        fresh = (now - snap.arrival_t) <= self.mission.safety.stale_after_s
        self._watch(fresh, now, snap)
        active = ~self.excluded
        alt_pred = -q_pred[:, 2]
        v_sp = np.zeros((self.n, 3))
        a_ff = np.zeros((self.n, 3))
        phase = self.phase
        if phase in ("arming", "climb") or (phase == "dgf" and self.paused):
            anchor = self._hold_at if phase == "dgf" else self._anchor
            v_sp[:, :2] = self.guidance.hold_xy(q_pred[:, :2], anchor)
            v_sp[:, 2] = self.guidance.vertical(alt_pred)
            if phase == "arming":
                v_sp[~self.in_flight] = 0.0  # zero setpoints until armed (PX4 wants the stream first)
        elif phase == "dgf":
            v_sp, a_ff = self._dgf_cycle(now, ned, snap.vel, q_pred, v_pred, alt_pred, active)
        if self.envelope is not None and phase in ("climb", "dgf"):
            env = self.envelope.apply(q_pred[:, :2], alt_pred, v_sp, a_ff, active & self.in_flight,
                                      dgf=phase == "dgf")
            v_sp, a_ff = env.v_sp, env.a_ff
            for ev in env.events:
                ev = dict(ev)
                self._event(ev.pop("kind"), **ev)
        v_sp[~active] = 0.0
        a_ff[~active] = 0.0
        late = (time.monotonic() - deadline_wall) * self.clock.scale
        if late > self.opt.stall_limit_s:
            self.stats.stalls += 1
            if not self._stalled:
                self._event("stall", late_s=round(late, 3))
            self._stalled = True
        else:
            self._stalled = False
            send = np.flatnonzero(self.streaming & active)
            vl, al = v_sp.tolist(), a_ff.tolist()
            sessions = self.sessions
            for i in send:
                sessions[i].send_setpoint(vl[i], al[i])
        self.predictor.commanded(t_eff, v_sp, a_ff)
        ages = now - snap.sample_t[active & fresh]
        self.stats.ages(ages)
        self._publish(now, ned, snap.vel, fresh)

    def _dgf_cycle(self, now, ned, vel, q_pred, v_pred, alt_pred, active):
        t = now - self._dgf_start - self._paused_total
        self._mission_t = t
        qh = np.where(active[:, None], q_pred[:, :2], ned[:, :2])
        ph = np.where(active[:, None], v_pred[:, :2], 0.0)
        out = self.controller.step(qh, ph, t, active)
        self._out = out
        v_h, a_h = self.guidance.from_accel(ph, out.u)
        v_sp = np.zeros((self.n, 3))
        a_ff = np.zeros((self.n, 3))
        v_sp[:, :2], a_ff[:, :2] = v_h, a_h
        v_sp[:, 2] = self.guidance.vertical(alt_pred)
        q_meas = ned[:, :2]
        self.metrics.update(t, q_meas, out.state, out.hole, out.through)
        if self.record is not None:
            self.record.append(t, q_meas, vel[:, :2], -ned[:, 2], out.state, out.hole, out.through,
                               out.u_alpha, out.u_beta, out.u_gamma)
        for ev in out.events:
            ev = dict(ev)
            kind = ev.pop("kind")
            self._event(kind, t=ev.pop("t", t), **ev)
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
        return v_sp, a_ff

    def _finish_dgf(self, why: str) -> None:
        if not self._dgf_done.is_set():
            self._event("dgf_end", reason=why)
            self._dgf_done.set()

    def _uplink_estimate(self, now: float) -> float:
        """Median one-way delay over vehicles with a measured round trip; refreshed each second."""
        if now >= self._next_uplink:
            self._next_uplink = now + 1.0
            measured = [s.rtt.one_way for s in self.sessions if s.rtt.measured]
            self._uplink = statistics.median(measured) if measured else 0.0
        return self._uplink

    def _watch(self, fresh: np.ndarray, now: float, snap) -> None:
        """Exclude vehicles that went stale or left OFFBOARD; report, never re-admit."""
        if not self.in_flight.any():
            return
        stale = self.in_flight & ~self.excluded & ~fresh
        for i in np.flatnonzero(stale):
            self._exclude(int(i), "stale", age_s=round(float(now - snap.arrival_t[i]), 3))
        if self.phase in ("climb", "dgf"):
            for s in self.sessions:
                i = s.index
                if self.excluded[i] or s.heartbeats < self._mode_ack_heartbeats[i] + 2:
                    continue
                if s.mode != Mode.OFFBOARD or not s.armed:
                    self._exclude(i, "left_offboard", mode=s.mode.value if s.mode else None, armed=s.armed)
        back = self.excluded & fresh & ~self._reported_back
        for i in np.flatnonzero(back):
            if self.exclude_reason[i] == "stale":
                self._reported_back[i] = True
                self._event("vehicle_back", uav=int(i), held_out=True)

    def _exclude(self, i: int, reason: str, **data: Any) -> None:
        self.excluded[i] = True
        self.streaming[i] = False
        self.exclude_reason[i] = reason
        self._event("stale" if reason == "stale" else "failsafe", uav=i, reason=reason, excluded=True, **data)

    # ---- outputs -----------------------------------------------------------------------------
    def _publish(self, now: float, ned: np.ndarray, vel: np.ndarray, fresh: np.ndarray) -> None:
        wall = time.monotonic()
        out = self._out
        if wall >= self._next_status:
            self._next_status = wall + 0.25
            self._status_update(self._status_dict(out), force=True)
        if self.observer is None or wall < self._next_state:
            return
        self._next_state = wall + 1.0 / self.opt.state_rate_hz
        vehicles = []
        names = self.controller.hole_names
        for i in range(self.n):
            vehicles.append({
                "id": i, "q": [round(float(ned[i, 0]), 3), round(float(ned[i, 1]), 3)],
                "alt": round(float(-ned[i, 2]), 3), "p": [round(float(vel[i, 0]), 3), round(float(vel[i, 1]), 3)],
                "state": int(out.state[i]) if out is not None else 0,
                "hole": names[out.hole[i]] if out is not None and out.hole[i] >= 0 else None,
                "passed": bool(out.through[i]) if out is not None else False,
                "active": bool(not self.excluded[i] and fresh[i]),
            })
        snapshot = {"t": round(self._mission_t, 3), "phase": self.phase, "paused": self.paused, "n": self.n,
                    "vehicles": vehicles, "holes": self.controller.hole_names}
        with contextlib.suppress(Exception):
            self.observer.on_state(snapshot)

    def _status_dict(self, out) -> dict[str, Any]:
        d: dict[str, Any] = {"phase": self.phase + (" (paused)" if self.paused else ""), "n": self.n,
                             "t": self._mission_t}
        if out is not None:
            counts = np.bincount(out.state.astype(np.int64), minlength=5)
            d["states"] = {STATE_NAMES[k]: int(counts[k]) for k in range(5)}
            names = self.controller.hole_names
            d["per_hole"] = {name: int(np.count_nonzero(out.through & (out.hole == h))) for h, name in enumerate(names)}
            d["passed"] = int(out.through.sum())
        d["excluded"] = int(self.excluded.sum())
        if self.stats.cycles:
            d["loop"] = {"rate_hz": 1.0 / self.mission.control.dt, "overruns": self.stats.overruns,
                         **self.stats.recent()}
        return d

    def _status_update(self, status: dict[str, Any], *, force: bool) -> None:
        wall = time.monotonic()
        if force or wall >= self._next_status:
            self._next_status = wall + 0.25
            self.status.update(status)

    async def _heartbeats(self) -> None:
        """GCS heartbeat at 1 Hz mission time on every link (PX4 counts a GCS as connected by it)."""
        while True:
            for s in self.sessions:
                s.send_gcs_heartbeat()
            await self.clock.sleep(1.0)

    async def _timesync(self) -> None:
        while True:
            for s in self.sessions:
                if s.target is not None:
                    s.send_timesync()
            await self.clock.sleep(1.0)

    def _finish(self, wall_time: float) -> dict[str, Any]:
        link = {"sent_commands": sum(s.commands.sent for s in self.sessions),
                "command_retries": sum(s.commands.retries for s in self.sessions),
                "rtt_ms_median": _median_ms([s.rtt.one_way * 2 for s in self.sessions if s.rtt.measured]),
                "origin_sources": sorted({s.origin_source for s in self.sessions if s.origin_source}),
                "tlog_frames": self.tlog.frames if self.tlog else 0,
                "stray_acks": sum(s.commands.stray_acks for s in self.sessions),
                "foreign_frames": sum(s.foreign_frames for s in self.sessions),
                "foreign_vehicles": sorted({f"{s.index}:{src[0]}/{src[1]}" for s in self.sessions
                                            for src in s.foreign_autopilots}),
                "peer_moves": sum(getattr(s.channel, "peer_moves", 0) for s in self.sessions)}
        rejected: dict[str, int] = {}
        for s in self.sessions:
            for k, v in s.rejected.items():
                rejected[k] = rejected.get(k, 0) + v
        link["rejected"] = dict(sorted(rejected.items()))
        decode: dict[str, int] = {}
        for s in self.sessions:
            for k, v in s.codec.stats.as_dict().items():
                decode[k] = decode.get(k, 0) + v
        link.update({f"rx_{k}": v for k, v in decode.items()})
        excluded = [{"uav": int(i), "reason": self.exclude_reason[i]} for i in np.flatnonzero(self.excluded)]
        extra = dict(mission=self.mission.name, algo=self.opt.algo, predictor=self.predictor.name,
                     time_scale=self.opt.time_scale, dt=self.mission.control.dt, wall_time_s=round(wall_time, 3),
                     loop=self.stats.summary(), link=link, excluded=excluded,
                     aborted=self.abort_reason, error=self.error, rejected_commands=self.rejected_commands,
                     phase_reached=self.phase,
                     safety=dict(self.envelope.counts) if self.envelope is not None else {})
        result = self.metrics.result(**extra)
        if self.abort_reason is not None or self.error is not None:
            result["success"] = False
        with contextlib.suppress(Exception):
            if self.record is not None:
                for ev in self.metrics.crash_events:
                    self.record.event(ev["t"], "wall_contact" if ev["kind"] == "contact" else "wall_crash",
                                      **{k: v for k, v in ev.items() if k not in ("kind", "t")})
                self.record.close(result)
        with contextlib.suppress(Exception):
            if self.tlog is not None:
                self.tlog.close()
        for s in self.sessions:
            s.close()
        return result


_SAFETY = {"geofence_breach", "altitude_limit", "separation_hold", "sysid_collision", "foreign_vehicle",
           "telemetry_rejected"}
_LOUD = {"ready", "offboard_refused", "armed", "climb", "start", "dgf_end", "hold", "land", "landed", "stale", "failsafe", "vehicle_back",
         "stall", "abort", "pause", "resume", "hold_failed", "climb_timeout", "command_rejected", "vehicle_reboot",
         *_SAFETY}
_WARN = {"stale", "failsafe", "vehicle_back", "stall", "abort", "hold_failed", "climb_timeout", "command_rejected",
         "vehicle_reboot", *_SAFETY}


def _short_list(items: list[str], limit: int = 6) -> str:
    more = f" (+{len(items) - limit} more)" if len(items) > limit else ""
    return ", ".join(items[:limit]) + more


def _median_ms(values: list[float]) -> float | None:
    return round(statistics.median(values) * 1e3, 3) if values else None
