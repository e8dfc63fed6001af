"""A swarm of SITL autopilots placed at a mission's spawn points, started and stopped as one.

PX4's own multi-vehicle script boots every instance at the same home, which puts the whole
swarm on one spot; here vehicle ``i`` boots at the mission's spawn point ``i`` (mission
frame → geodetic through the mission origin, with pymap3d), so what flies is what the
mission and the simulator describe. Vehicle ``i`` is MAVLink system ``i + 1`` and sends to
UDP ``127.0.0.1:14540 + i`` whichever autopilot it runs, so one ``--connect`` range covers a
mixed swarm.

Start-up is judged on what the children do: one that exits, or never heartbeats, ends the
start at once with its name and its log's last line (a :class:`SitlError`, exit 3), instead
of leaving the user to a ready timeout. The instances die with the launcher twice over: by
``PR_SET_PDEATHSIG`` where the kernel delivers it, and by a watchdog process
(:mod:`dgf_mav.sitl.watchdog`) that stops them when the launcher's end of a pipe closes.
Start instances from the main thread: ``PR_SET_PDEATHSIG`` fires when the *thread* that
forked exits.
"""
from __future__ import annotations

import selectors
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

from dgf_mav.errors import InputError, LinkError
from dgf_mav.sitl.builds import Build
from dgf_mav.sitl.instance import Home, Instance

__all__ = ["SitlError", "SitlSwarm", "has_heartbeat"]

HEARTBEAT_TIMEOUT_S = 90.0  # 8 PX4 booting together on 2 cores take ~10 s; be generous


class SitlError(LinkError):
    """An instance died or never spoke: the message names it and quotes its log."""


class SitlSwarm:
    """N instances; use as a context manager so they are always stopped."""

    def __init__(self, autopilots: list[str], builds: dict[str, Build], homes: list[Home], out_dir: Path, *,
                 speedup: float = 1.0) -> None:
        if len(autopilots) != len(homes):
            raise InputError(f"{len(autopilots)} autopilots for {len(homes)} homes")
        self.out_dir = Path(out_dir)
        self.speedup = speedup
        self.instances = [
            Instance(i, builds[ap], homes[i], self.out_dir / f"{i:03d}-{ap}", speedup=speedup)
            for i, ap in enumerate(autopilots)]
        self._watchdog: _Watchdog | None = None

    @property
    def count(self) -> int:
        return len(self.instances)

    @property
    def ports(self) -> list[int]:
        return [inst.port for inst in self.instances]

    @property
    def url(self) -> str:
        """The ``--connect`` URL that covers the whole swarm."""
        first, last = self.ports[0], self.ports[-1]
        return f"udpin://0.0.0.0:{first}" if first == last else f"udpin://0.0.0.0:{first}-{last}"

    def __enter__(self) -> "SitlSwarm":
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def start(self) -> None:
        """Start every instance (no waiting); a binary that cannot be executed is an InputError."""
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self._watchdog = _Watchdog()
        for inst in self.instances:
            inst.start()
            self._watchdog.tell(f"+{inst.pid}")

    def check(self) -> None:
        """Raise :class:`SitlError` for the first instance that has exited."""
        for inst in self.instances:
            code = inst.returncode()
            if code is not None:
                raise SitlError(f"{inst.label} exited with code {code}: {inst.last_log_line()} "
                                f"(log {inst.log_path})")

    def wait_heartbeats(self, timeout: float = HEARTBEAT_TIMEOUT_S,
                        on_heartbeat: Callable[[Instance, float], None] | None = None) -> None:
        """Listen on each instance's port until it heartbeats; the sockets are closed after, so
        the flight can bind the same ports."""
        sel = selectors.DefaultSelector()
        socks: list[socket.socket] = []
        started = time.monotonic()
        try:
            for inst in self.instances:
                sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(sock)
                try:
                    sock.bind(("127.0.0.1", inst.port))
                except OSError as err:
                    time.sleep(0.5)  # an instance that fails at start is the better message: give it time
                    self.check()
                    raise SitlError(f"udp port {inst.port} for {inst.label} is taken ({err.strerror}): "
                                    f"is another swarm or flight running?") from None
                sock.setblocking(False)
                sel.register(sock, selectors.EVENT_READ, inst)
            waiting = {inst.index for inst in self.instances}
            while waiting:
                self.check()
                if time.monotonic() - started > timeout:
                    late = [self.instances[i] for i in sorted(waiting)]
                    first = late[0]
                    raise SitlError(f"no heartbeat within {timeout:g} s from {len(late)} instance(s), first "
                                    f"{first.label}: {first.last_log_line()} (log {first.log_path})")
                for key, _ in sel.select(0.2):
                    inst = key.data
                    try:
                        data = key.fileobj.recv(65535)  # type: ignore[union-attr]
                    except OSError:
                        continue
                    if inst.index in waiting and has_heartbeat(data):
                        waiting.discard(inst.index)
                        sel.unregister(key.fileobj)
                        if on_heartbeat is not None:
                            on_heartbeat(inst, time.monotonic() - started)
        finally:
            sel.close()
            for sock in socks:
                sock.close()

    def stop(self, timeout: float = 10.0) -> None:
        """Stop every instance together: SIGTERM to each group, then SIGKILL what is left."""
        for inst in self.instances:
            inst.terminate()
        deadline = time.monotonic() + timeout
        for inst in self.instances:
            inst.reap(deadline)
            if self._watchdog is not None and inst.pid is not None:
                self._watchdog.tell(f"-{inst.pid}")
        if self._watchdog is not None:
            self._watchdog.close()
            self._watchdog = None


class _Watchdog:
    """Our end of the watchdog's pipe (see :mod:`dgf_mav.sitl.watchdog`)."""

    def __init__(self) -> None:
        self.process = subprocess.Popen(
            [sys.executable, "-m", "dgf_mav.sitl.watchdog"], stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL, start_new_session=True)

    def tell(self, line: str) -> None:
        try:
            assert self.process.stdin is not None
            self.process.stdin.write(line.encode() + b"\n")
            self.process.stdin.flush()
        except (BrokenPipeError, OSError):
            pass  # the watchdog is gone: the stop by pid still happens here

    def close(self) -> None:
        self.tell("exit")
        try:
            assert self.process.stdin is not None
            self.process.stdin.close()
        except OSError:
            pass
        try:
            self.process.wait(5.0)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()


def has_heartbeat(data: bytes) -> bool:
    """Whether a datagram holds a MAVLink 1 or 2 HEARTBEAT frame (by header only)."""
    i, n = 0, len(data)
    while i + 8 <= n:
        magic = data[i]
        if magic == 0xFD and i + 10 <= n:
            length, flags = data[i + 1], data[i + 2]
            msgid = data[i + 7] | data[i + 8] << 8 | data[i + 9] << 16
            if msgid == 0:
                return True
            i += 10 + length + 2 + (13 if flags & 1 else 0)
        elif magic == 0xFE:
            if data[i + 5] == 0:
                return True
            i += 6 + data[i + 1] + 2
        else:
            i += 1
    return False

