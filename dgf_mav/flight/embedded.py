"""The embedded default: ``dgf-mav fly MISSION`` with no URLs starts the mock swarm itself.

It runs as a child process (``python -m mock_autopilot``), not in our event loop: on a 2-core
machine the mock's 200 Hz physics and the controller each get a core, and the two still meet
only over real UDP, exactly as with PX4 SITL. Ports are chosen free at random so a SITL
instance on 14540+ (or a second flight) is never disturbed. The child runs in its own session
(our Ctrl-C must not kill it before the safe stop) and watches our pid, so a ``kill -9`` of
``fly`` does not leave an orphaned swarm holding the ports.

The mock knows nothing of missions: we hand it the spawn points as data, a positions file
(``mock_positions.json`` in the run's out dir, or a private temporary folder without one)
plus the mission origin, so it stands exactly where ``sim`` would put the swarm.

Its stderr is read all along (a full pipe would stall the child) and its last lines kept: a
child that exits during the flight ("Address already in use", a bad argument) ends the run at
once through :meth:`EmbeddedSwarm.watch`, with the child's own words, instead of a 30 s wait
for MAVLink that never comes.
"""
from __future__ import annotations

import asyncio
import collections
import contextlib
import json
import os
import shutil
import signal
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from dgf_mav.link.ports import free_udp_block
from dgf_mav.link.urls import Endpoint
from dgf_mav.mission import load_mission
from dgf_mav.mission.scenario import initial_positions

__all__ = ["EmbeddedSwarm", "POSITIONS_FILE"]

POSITIONS_FILE = "mock_positions.json"


@dataclass
class EmbeddedSwarm:
    mission_path: Path
    count: int
    time_scale: float = 1.0
    loss: float = 0.0
    delay_ms: float = 0.0
    signing_key: str | None = None
    extra_args: tuple[str, ...] = ()
    out_dir: Path | None = None  # where the positions file goes (the run's out dir)
    process: asyncio.subprocess.Process | None = None
    base_port: int = 0
    _tmp: str | None = None
    stderr_tail: collections.deque = field(default_factory=lambda: collections.deque(maxlen=20))
    _reader: asyncio.Task | None = None

    @property
    def endpoints(self) -> list[Endpoint]:
        return [Endpoint("udpin", "127.0.0.1", self.base_port + i) for i in range(self.count)]

    async def __aenter__(self) -> "EmbeddedSwarm":
        self.base_port = free_udp_block(2 * self.count)  # ours, then the mock's
        positions, origin = self._write_positions()
        args = [sys.executable, "-m", "mock_autopilot", "--count", str(self.count), "--positions", str(positions),
                "--origin", origin,
                "--base-port", str(self.base_port), "--local-port-base", str(self.base_port + self.count),
                "--time-scale", repr(self.time_scale), "--watch-parent", str(os.getpid())]
        if self.loss:
            args += ["--loss", repr(self.loss)]
        if self.delay_ms:
            args += ["--delay", repr(self.delay_ms)]
        env = dict(os.environ)
        if self.signing_key:  # through the environment: argv is visible to every user in ps
            env["MOCK_AUTOPILOT_SIGNING_KEY"] = self.signing_key
        args += list(self.extra_args)
        self.process = await asyncio.create_subprocess_exec(
            *args, env=env, stdin=asyncio.subprocess.DEVNULL, stdout=asyncio.subprocess.DEVNULL,
            stderr=asyncio.subprocess.PIPE, start_new_session=True)  # our Ctrl-C must not kill it first
        self._reader = asyncio.create_task(self._read_stderr(), name="mock-stderr")
        return self

    async def _read_stderr(self) -> None:
        assert self.process is not None and self.process.stderr is not None
        async for raw in self.process.stderr:
            line = raw.decode("utf-8", "replace").rstrip()
            if line:
                self.stderr_tail.append(line)

    async def watch(self, on_exit: Callable[[str], None]) -> None:
        """Wait for the child; if it exits (on its own: we are still flying), ``on_exit(message)``."""
        assert self.process is not None
        await self.process.wait()
        if self._reader is not None:
            with contextlib.suppress(asyncio.TimeoutError):
                await asyncio.wait_for(asyncio.shield(self._reader), 2.0)
        on_exit(self.failed() or "embedded mock swarm exited")

    async def __aexit__(self, *exc: object) -> None:
        await self.stop()

    def _write_positions(self) -> tuple[Path, str]:
        mission = load_mission(self.mission_path)
        spawn = initial_positions(mission, n=self.count)
        if self.out_dir is not None:
            folder = Path(self.out_dir)
            folder.mkdir(parents=True, exist_ok=True)
        else:
            self._tmp = tempfile.mkdtemp(prefix="dgf-mav-mock-")
            folder = Path(self._tmp)
        path = folder / POSITIONS_FILE
        path.write_text(json.dumps([[float(n), float(e)] for n, e in spawn]) + "\n", encoding="utf-8")
        o = mission.origin
        return path, f"{o.lat!r},{o.lon!r},{o.alt!r}"

    def failed(self) -> str | None:
        """The mock's error line if it exited (bad arguments, ports taken)."""
        if self.process is None or self.process.returncode is None:
            return None
        last = self.stderr_tail[-1] if self.stderr_tail else "no message"
        return f"embedded mock swarm exited with code {self.process.returncode}: {last}"

    async def stop(self) -> None:
        try:
            await self._stop_process()
            if self._reader is not None:
                self._reader.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await self._reader
        finally:
            if self._tmp is not None:
                shutil.rmtree(self._tmp, ignore_errors=True)
                self._tmp = None

    async def _stop_process(self) -> None:
        proc = self.process
        if proc is None or proc.returncode is not None:
            return
        with contextlib.suppress(ProcessLookupError):
            proc.send_signal(signal.SIGTERM)
        try:
            await asyncio.wait_for(proc.wait(), 5.0)
        except asyncio.TimeoutError:
            with contextlib.suppress(ProcessLookupError):
                proc.kill()
            await proc.wait()
