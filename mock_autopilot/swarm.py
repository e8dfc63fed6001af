"""N mock vehicles in one asyncio process: sockets, the shared clock, fault injection.

Why one swarm-wide tick instead of a task per vehicle: 200 vehicles × ~20 streams as separate
asyncio timers cost more in scheduling than in work. One loop steps the vectorised physics at
a fixed simulated rate, then asks each vehicle for what is due (a single comparison when
nothing is). Sockets follow PX4 SITL: vehicle i binds ``local_port_base + i`` and sends to
``remote_host:base_port + i`` (the offboard link, where faults are injected); with
``gcs_port`` set, also a ground-station link (:mod:`mock_autopilot.gcs`).

Partner address, as PX4's mavlink_receiver does it for a link whose configured partner is
localhost: the first datagram received fixes the partner to its sender, once
(``partner="first"``). ``partner="last"`` follows every new sender instead (handy when several
clients take turns in a test). The GCS link always answers whoever spoke last.
"""
from __future__ import annotations

import asyncio
import math
import time
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from mock_autopilot import streams
from mock_autopilot.autopilot import BootTiming, Vehicle
from mock_autopilot.errors import BindError
from mock_autopilot.estimate import EstimateError, EstimatorModel, as_estimate_error, gps_wander
from mock_autopilot.faults import FaultInjector
from mock_autopilot.firmware import firmwares_for
from mock_autopilot.frames import DEFAULT_ORIGIN, Frames
from mock_autopilot.gcs import GCS_LEAN, GCS_NORMAL, GcsLinks
from mock_autopilot.physics import SwarmPhysics
from mock_autopilot.response import responses_for
from mock_autopilot.snapshot import VehicleState
from mock_autopilot.spawn import from_mission, line_spawn
from mock_autopilot.wire import Wire, as_signing

__all__ = ["MockSwarm", "VehicleState", "line_spawn"]

Address = tuple[str, int]
OFFBOARD, GCS = 0, 1  # link indices of a vehicle


class _Endpoint(asyncio.DatagramProtocol):
    def __init__(self, swarm: "MockSwarm", i: int) -> None:
        self.swarm = swarm
        self.i = i

    def datagram_received(self, data: bytes, addr: Address) -> None:  # type: ignore[override]
        self.swarm._inbound(self.i, data, addr)

    def error_received(self, exc: Exception) -> None:
        # ICMP port unreachable while nobody listens yet: normal for UDP telemetry.
        self.swarm.counters["socket_errors"] += 1


class MockSwarm:
    """``async with MockSwarm(count=3, base_port=...) as swarm:`` runs N vehicles until exit."""

    def __init__(
        self,
        *,
        count: int,
        base_port: int = 14540,
        local_port_base: int = 14580,
        host: str = "127.0.0.1",
        remote_host: str = "127.0.0.1",
        mission: object | str | Path | None = None,
        spawn: np.ndarray | Sequence[Sequence[float]] | None = None,
        origin: tuple[float, float, float] | None = None,
        time_scale: float = 1.0,
        loss: float = 0.0,
        delay_ms: float = 0.0,
        jitter_ms: float = 0.0,
        duplicate: float = 0.0,
        sysids: Sequence[int] | None = None,
        signing: object = None,
        seed: int | None = None,
        profile: str | dict[int, float] = "full",
        boot: BootTiming | None = None,
        gps_noise: float = 0.0,
        physics_rate: float = 200.0,
        partner: str = "first",
        autopilot: str | Sequence[str] = "px4",
        gcs_port: int | None = None,
        gcs_host: str = "127.0.0.1",
        gcs_local_port_base: int = 18570,
        responses: str | Sequence[str] | None = None,
        estimate_error: EstimateError | str | None = None,
    ) -> None:
        if count < 1:
            raise ValueError("count must be at least 1")
        if time_scale <= 0 or not math.isfinite(time_scale):
            raise ValueError("time_scale must be a positive number")
        if physics_rate < 100:
            raise ValueError("physics_rate must be at least 100 Hz")
        if sysids is not None and (len(sysids) != count or not all(1 <= int(s) <= 255 for s in sysids)):
            raise ValueError(f"sysids must be {count} system ids in 1-255")
        if partner not in ("first", "last"):
            raise ValueError("partner must be 'first' or 'last'")
        for port in (base_port, base_port + count - 1, local_port_base, local_port_base + count - 1):
            if not 1 <= port <= 65535:
                raise ValueError(f"port {port} out of range for {count} vehicles")
        if mission is not None:
            # Convenience for dgf-mav users: its spawn points (exactly where `sim` places them).
            mission_spawn, mission_origin, _n = from_mission(mission, count)
            spawn = mission_spawn if spawn is None else spawn
            origin = mission_origin if origin is None else origin
        spawn_ne = line_spawn(count) if spawn is None else np.asarray(spawn, dtype=float)
        if spawn_ne.shape != (count, 2):
            raise ValueError(f"spawn needs {count} [north, east] pairs, got shape {spawn_ne.shape}")
        if origin is None:
            origin = DEFAULT_ORIGIN
        self.count = count
        self.base_port = base_port
        self.local_port_base = local_port_base
        self.host = host
        self.remote_host = remote_host
        self.time_scale = float(time_scale)
        self.dt = 1.0 / physics_rate
        self.signing = as_signing(signing)
        self.gcs_port = gcs_port
        self.gcs_host = gcs_host
        self.profile = streams.PROFILES[profile] if isinstance(profile, str) else profile
        self.firmwares = firmwares_for(autopilot, count)  # PX4 unless asked; may be mixed
        self.boot = boot
        self.partner_policy = partner
        self.physics = SwarmPhysics(count, rate=physics_rate)
        # Velocity response per vehicle: a profile name or file each; default its firmware's.
        for i, response in enumerate(responses_for(responses, [fw.name for fw in self.firmwares])):
            self.physics.set_response(i, response)
        self.frames = Frames(self.physics, origin=origin, spawn_ne=spawn_ne)
        self._rng = np.random.default_rng(seed)
        self.gps_noise = gps_noise
        self.estimator = EstimatorModel(count, as_estimate_error(estimate_error), self._rng, report_bias=self.physics.vel_bias)
        self.frames.estimator = self.estimator if self.estimator.active else None  # truth = physics - error
        self.faults_out = FaultInjector(loss=loss, delay_ms=delay_ms, jitter_ms=jitter_ms, duplicate=duplicate,
                                        seed=seed)
        self.faults_in = FaultInjector(loss=loss, delay_ms=delay_ms, jitter_ms=jitter_ms, duplicate=duplicate,
                                       seed=None if seed is None else seed + 1)
        # PX4 SITL gives instance i sysid i+1; ``sysids`` overrides it (collision tests).
        self.sysids = [int(s) for s in sysids] if sysids is not None else [i + 1 for i in range(count)]
        self.vehicles: list[Vehicle] = [
            fw.vehicle(i, sysid=self.sysids[i], physics=self.physics, frames=self.frames,
                       profile=self.profile if fw.streams is None else fw.streams,
                       gcs_profile=None if gcs_port is None else self._gcs_profile(fw, profile),
                       boot=fw.boot if boot is None else boot)
            for i, fw in enumerate(self.firmwares)
        ]
        for vehicle in self.vehicles if self.estimator.active else ():  # only they have a truth to send
            vehicle.BUILDERS = {**vehicle.BUILDERS, **streams.TRUTH_BUILDERS}
        self.codecs = [self._codec(i) for i in range(count)]
        self.gcs: GcsLinks | None = None if gcs_port is None else GcsLinks(
            count=count, bind_host=host, host=gcs_host, port=gcs_port, local_port_base=gcs_local_port_base,
            codec=self._codec, on_datagram=self._gcs_inbound)
        self.alive = [True] * count
        self.muted = [False] * count  # downlink dead: hears the ground, says nothing
        self.partners: list[Address] = [(remote_host, base_port + i) for i in range(count)]
        self._latched = [False] * count
        self.counters: Counter[str] = Counter()
        self.tx, self.rx = [0] * count, [0] * count
        self._transports: list[asyncio.DatagramTransport] = []
        self._task: asyncio.Task | None = None
        self._wall0 = self._sim0 = 0.0
        self.max_lag = 0.0  # worst simulated-time lag behind the wall clock × time_scale

    def _codec(self, i: int) -> Wire:
        return Wire(sysid=self.sysids[i], compid=mavlink.MAV_COMP_ID_AUTOPILOT1, signing=self.signing)

    @staticmethod
    def _gcs_profile(fw: object, profile: str | dict[int, float]) -> dict[int, float]:
        own = getattr(fw, "gcs_streams", None)
        return own if own is not None else GCS_LEAN if profile == "lean" else GCS_NORMAL

    # ---------------------------------------------------------------- lifecycle

    async def start(self) -> "MockSwarm":
        loop = asyncio.get_running_loop()
        try:
            for i in range(self.count):
                transport, _ = await loop.create_datagram_endpoint(
                    lambda i=i: _Endpoint(self, i), local_addr=(self.host, self.local_port_base + i)
                )
                self._transports.append(transport)  # type: ignore[arg-type]
        except OSError as err:
            self._close()
            raise BindError(
                f"cannot bind UDP {self.host}:{self.local_port_base + len(self._transports)}: {err.strerror or err}"
            ) from None
        if self.gcs is not None:
            try:
                await self.gcs.open()
            except BindError:
                self._close()
                raise
        self._wall0 = time.monotonic()
        self._sim0 = self.physics.time
        self._task = asyncio.create_task(self._run(), name="mock-swarm-tick")
        return self

    async def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()
            try:
                await self._task
            except asyncio.CancelledError:
                pass
            self._task = None
        self._close()

    def _close(self) -> None:
        for transport in self._transports:
            transport.close()
        self._transports = []
        if self.gcs is not None:
            self.gcs.close()

    async def __aenter__(self) -> "MockSwarm":
        return await self.start()

    async def __aexit__(self, *exc: object) -> None:
        await self.stop()

    # ---------------------------------------------------------------- clock and tick

    def target_sim_time(self) -> float:
        """Where simulated time should be now, from the wall clock."""
        return self._sim0 + (time.monotonic() - self._wall0) * self.time_scale

    @property
    def sim_time(self) -> float:
        return self.physics.time

    async def _run(self) -> None:
        wall_tick = max(self.dt / self.time_scale, 0.001)
        next_wall = time.monotonic()
        while True:
            self._tick()
            next_wall += wall_tick
            delay = next_wall - time.monotonic()
            if delay < -0.5:  # fell far behind (suspended, overloaded): do not spin to catch up
                next_wall = time.monotonic()
                delay = 0.0
            await asyncio.sleep(max(delay, 0.0))

    def _tick(self) -> None:
        physics = self.physics
        target = self.target_sim_time()
        steps = 0
        while physics.time + self.dt <= target + 1e-9 and steps < 200:
            if self.gps_noise > 0:
                gps_wander(self.frames.noise, self.gps_noise, self.dt, self._rng)
            if self.estimator.active:
                self.estimator.step(self.dt)
            physics.step(self.dt)
            steps += 1
        self.max_lag = max(self.max_lag, target - physics.time - self.dt)
        now = physics.time
        for i, vehicle in enumerate(self.vehicles):
            if not self.alive[i]:
                continue
            if now >= vehicle.next_update or now >= vehicle.next_due or vehicle.outbox:
                links = vehicle.poll(now)
                if links[OFFBOARD]:
                    self._send(i, links[OFFBOARD])
                if len(links) > GCS and links[GCS] and self.gcs is not None:
                    self.gcs.send(i, links[GCS])
            if vehicle.reboot_requested:
                self.reboot(i)

    # ---------------------------------------------------------------- bytes in and out

    def _send(self, i: int, msgs: list[mavlink.MAVLink_message]) -> None:
        if not self._transports:
            return
        if self.muted[i]:
            self.counters["tx_while_muted"] += len(msgs)
            return
        transport = self._transports[i]
        addr = self.partners[i]
        codec = self.codecs[i]
        faults = self.faults_out
        loop = asyncio.get_running_loop() if faults.active else None
        for msg in msgs:
            data = codec.encode(msg)
            self.tx[i] += 1
            if loop is None:
                transport.sendto(data, addr)
                continue
            for delay in faults.plans():
                if delay == 0:
                    transport.sendto(data, addr)
                else:
                    loop.call_later(delay, self._sendto_later, i, transport, data, addr)

    def _gcs_inbound(self, i: int, data: bytes, addr: Address) -> None:
        if not self.alive[i] or self.gcs is None:
            self.counters["rx_while_dead"] += 1
            return
        vehicle = self.vehicles[i]
        now = self.physics.time
        replies: list[mavlink.MAVLink_message] = []
        for msg in self.gcs.decode(i, data, addr):
            replies.extend(vehicle.handle(msg, now, link=GCS))
        if replies:
            self.gcs.send(i, replies)
        if vehicle.reboot_requested:
            self.reboot(i)

    def _sendto_later(self, i: int, transport: asyncio.DatagramTransport, data: bytes, addr: Address) -> None:
        if not transport.is_closing() and self.alive[i]:
            transport.sendto(data, addr)

    def _inbound(self, i: int, data: bytes, addr: Address) -> None:
        if not self.alive[i]:
            self.counters["rx_while_dead"] += 1
            return
        faults = self.faults_in
        if faults.active:
            for delay in faults.plans():
                if delay > 0:
                    asyncio.get_running_loop().call_later(delay, self._receive, i, data, addr)
                else:
                    self._receive(i, data, addr)
            return
        self._receive(i, data, addr)

    def _receive(self, i: int, data: bytes, addr: Address) -> None:
        if not self.alive[i]:
            return
        self.rx[i] += 1
        if self.partner_policy == "last" or not self._latched[i]:
            self.partners[i] = (addr[0], addr[1])
            self._latched[i] = True
        vehicle = self.vehicles[i]
        now = self.physics.time
        replies: list[mavlink.MAVLink_message] = []
        for msg in self.codecs[i].decode(data):
            replies.extend(vehicle.handle(msg, now))
        if replies:
            self._send(i, replies)
        if vehicle.reboot_requested:
            self.reboot(i)

    # ---------------------------------------------------------------- faults for tests

    def kill(self, i: int) -> None:
        """Vehicle ``i`` goes silent both ways (a crashed or powered-off autopilot)."""
        self.alive[i] = False

    def mute(self, i: int, muted: bool = True) -> None:
        """Vehicle ``i`` hears and obeys the ground but sends nothing (a failed downlink radio)."""
        self.muted[i] = muted

    def reboot(self, i: int) -> None:
        """Power-cycle vehicle ``i``: state reset on the ground at its spawn, boot delays again."""
        self.vehicles[i].power_on(self.physics.time)
        self.estimator.reset(i)
        self.codecs[i] = self._codec(i)
        self.partners[i] = (self.remote_host, self.base_port + i)
        if self.gcs is not None:
            self.gcs.reset(i)
        self._latched[i] = False
        self.alive[i] = True

    # ---------------------------------------------------------------- inspection

    def positions(self) -> np.ndarray:
        """``(count, 3)`` NED metres in the mission frame."""
        return self.frames.mission_position()

    def state(self, i: int) -> VehicleState:
        v, ph = self.vehicles[i], self.physics
        return VehicleState(
            sysid=v.sysid, position=tuple(float(c) for c in self.frames.mission_position()[i]),  # type: ignore[arg-type]
            local_position=tuple(float(c) for c in ph.pos[i]),  # type: ignore[arg-type]
            velocity=tuple(float(c) for c in ph.vel[i]),  # type: ignore[arg-type]
            mode=v.mode, mode_name=v.mode_name, armed=v.armed, landed=v.landed, alive=self.alive[i],
            sim_time=ph.time,
        )

    def stats(self, i: int) -> dict[str, int]:
        """Counters of vehicle ``i``: decode drops, refusals, handled messages, datagrams."""
        out = dict(self.codecs[i].stats.as_dict())
        out.update(self.vehicles[i].counters)
        out["tx_datagrams"], out["rx_datagrams"] = self.tx[i], self.rx[i]
        if self.gcs is not None:
            out.update(self.gcs.stats(i))
        return out

    async def wait_for(self, condition: Callable[[], bool], *, timeout: float, what: str = "condition") -> None:
        """Poll ``condition`` every few ms of wall time; raise ``TimeoutError`` naming ``what``."""
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                raise TimeoutError(f"timed out after {timeout} s waiting for {what}")
            await asyncio.sleep(0.01)
