"""A flight against the mock swarm in a child process (real UDP, its own core), with hooks to
inject faults into the flight's tasks. The mock being a separate process matters: a fault that
blocks our event loop must not also freeze the vehicles, or nothing would fail safe."""
from __future__ import annotations

import asyncio
import json
import socket
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as M

from dgf_mav.flight.embedded import EmbeddedSwarm
from dgf_mav.flight.flight import Flight, FlightOptions
from dgf_mav.link.dialects import Mode, px4
from dgf_mav.link.ports import free_udp_block
from dgf_mav.mission import load_mission

ROOT = Path(__file__).resolve().parents[2]
MISSION = ROOT / "missions" / "two_holes.yaml"
SCALE = 4.0


class Recorder:
    """Observer keeping what it saw; ``fault`` may be set to make it misbehave."""

    def __init__(self) -> None:
        self.events: list[dict] = []
        self.states = 0
        self.fault: Callable[[], None] | None = None

    def on_state(self, snapshot: dict) -> None:
        self.states += 1
        if self.fault is not None:
            self.fault()

    def on_event(self, event: dict) -> None:
        self.events.append(event)

    def kinds(self) -> list[str]:
        return [e["kind"] for e in self.events]


async def until(cond: Callable[[], bool], timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        await asyncio.sleep(0.02)


def read_events(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines() if line.strip()]


def metrics(out: Path) -> dict:
    return json.loads((out / "metrics.json").read_text())


async def fly(tmp_path: Path, *, n: int = 3, setup: Callable[[Flight, Recorder], None] = lambda f, r: None,
              during: Callable[[Flight, Recorder, EmbeddedSwarm], Any] | None = None,
              options: dict | None = None, controller: Any = None,
              timeout: float = 150.0) -> tuple[Flight, Recorder, BaseException | None, dict | None, float]:
    """Fly; ``during`` (async) runs once the DGF phase is on. Returns the flight, its
    observer, what ``run()`` raised, what it returned, and the wall seconds from the fault
    (``flight.fault_at``, set by ``during`` or ``setup``) to the end of ``run()``."""
    mission = load_mission(MISSION)
    out = tmp_path / "run"
    rec = Recorder()
    gcs = GcsWatch()
    async with EmbeddedSwarm(MISSION, n, time_scale=SCALE, out_dir=tmp_path,
                             extra_args=("--gcs-port", str(gcs.port), "--gcs-local-port-base", "0")) as swarm:
        swarm.gcs = gcs
        flight = Flight(mission, swarm.endpoints, options=FlightOptions(time_scale=SCALE, **(options or {})),
                        out_dir=out, observer=rec, controller=controller)
        flight.fault_at = None
        setup(flight, rec)
        run = asyncio.ensure_future(flight.run())
        if during is not None:
            await until(lambda: flight.phase == "dgf" or run.done(), timeout, "the DGF phase")
            if not run.done():
                await during(flight, rec, swarm)
        error: BaseException | None = None
        result = None
        try:
            result = await asyncio.wait_for(run, timeout)
        except Exception as err:  # noqa: BLE001 - the test looks at it
            error = err
        ended = time.monotonic()
        flight.gcs_modes = await gcs.modes_after(flight, timeout=15.0)
        flight.held_at = gcs.held_at
    gcs.close()
    took = ended - flight.fault_at if flight.fault_at is not None else float("nan")
    return flight, rec, error, result, took


class GcsWatch:
    """The mock's own ground-station link, read with pymavlink: what each vehicle says its
    mode is, independent of the flight's sessions (closed when ``run()`` ends)."""

    def __init__(self) -> None:
        self.port = free_udp_block(1)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", self.port))
        self.sock.setblocking(False)
        self.mav = M.MAVLink(None)
        self.mav.robust_parsing = True
        self.modes: dict[int, Mode] = {}
        self.dialect = px4()
        self.held_at: float | None = None  # monotonic time every armed vehicle first said Hold

    def _drain(self) -> None:
        while True:
            try:
                data = self.sock.recv(65535)
            except BlockingIOError:
                return
            for msg in self.mav.parse_buffer(data) or []:
                if msg.get_type() == "HEARTBEAT" and msg.autopilot == M.MAV_AUTOPILOT_PX4:
                    self.modes[msg.get_srcSystem()] = self.dialect.mode_of(msg.custom_mode)

    async def modes_after(self, flight: Flight, timeout: float) -> dict[int, Mode]:
        """Wait (bounded) until every vehicle the flight armed reports Hold; the modes seen."""
        armed = {s.target[0] for s in flight.sessions if s.target and flight.roster.in_flight[s.index]}
        if not armed:
            return {}  # ended before arming: nothing to hold
        deadline = time.monotonic() + timeout
        self.modes.clear()
        while time.monotonic() < deadline:
            self._drain()
            if armed and all(self.modes.get(k) == Mode.HOLD for k in armed):
                self.held_at = time.monotonic()
                break
            await asyncio.sleep(0.05)
        return {k: self.modes.get(k) for k in armed}

    def close(self) -> None:
        self.sock.close()
