"""One SITL autopilot process: its command line, its folder and log, and its life and death.

Each instance runs in a working folder of its own (PX4 writes parameters, dataman and logs
there; ArduCopter its eeprom.bin), with stdin closed and stdout+stderr in ``console.log`` in
that folder, in a process group of its own (so our Ctrl-C reaches us first and the safe stop
happens before anything dies, and so the stop can reach every child it forked). It is tied
to the launcher's life by ``PR_SET_PDEATHSIG``: the kernel kills it when the launcher dies,
even by ``kill -9``, where no cleanup code of ours can run. Stopping is by process group id,
never by name, so another user's or another swarm's autopilots are never touched.
"""
from __future__ import annotations

import ctypes
import os
import re
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

from dgf_mav.errors import InputError
from dgf_mav.sitl.builds import Build

__all__ = ["BASE_PORT", "Home", "Instance"]

BASE_PORT = 14540  # PX4's offboard convention (14540 + instance); ArduCopter is told the same
_PR_SET_PDEATHSIG = 1
_ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")


@dataclass(frozen=True)
class Home:
    """Where an instance boots: geodetic, altitude metres AMSL, heading degrees."""

    lat: float
    lon: float
    alt: float
    heading: float = 0.0


def _tie_to_parent(parent: int) -> None:
    """Runs in the child between fork and exec: die with the parent, even on SIGKILL."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):  # not Linux: the autopilot's own parent watch remains
        pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)


class Instance:
    """Instance ``index`` (0-based) of a swarm; MAVLink system id ``index + 1``."""

    def __init__(self, index: int, build: Build, home: Home, workdir: Path, *, speedup: float = 1.0,
                 port: int | None = None) -> None:
        self.index = index
        self.build = build
        self.home = home
        self.workdir = Path(workdir)
        self.speedup = speedup
        self.port = BASE_PORT + index if port is None else port
        self.process: subprocess.Popen[bytes] | None = None
        self.log_path = self.workdir / "console.log"

    @property
    def autopilot(self) -> str:
        return self.build.autopilot

    @property
    def sysid(self) -> int:
        return self.index + 1

    @property
    def label(self) -> str:
        return f"{self.autopilot} instance {self.index} (sysid {self.sysid}, udp {self.port})"

    def command(self) -> tuple[list[str], dict[str, str]]:
        """argv and the environment additions for this instance."""
        h = self.home
        if self.autopilot == "px4":
            if self.port != BASE_PORT + self.index:
                raise InputError("PX4 SITL sends to 14540 + its instance number; another port is not possible")
            env = {"PX4_SYS_AUTOSTART": "10040", "PX4_SIMULATOR": "sihsim", "PX4_SIM_MODEL": "sihsim_quadx",
                   "PX4_HOME_LAT": f"{h.lat:.9f}", "PX4_HOME_LON": f"{h.lon:.9f}", "PX4_HOME_ALT": f"{h.alt:.3f}"}
            if self.speedup != 1.0:  # SIH runs in lockstep: its physics, estimator and streams all follow
                env["PX4_SIM_SPEED_FACTOR"] = f"{self.speedup:g}"
            return [str(self.build.binary), "-i", str(self.index), "-d", str(self.build.data)], env
        argv = [str(self.build.binary), "--model", "+", "--speedup", f"{self.speedup:g}",
                "--defaults", str(self.build.data), f"-I{self.index}", "--sysid", str(self.sysid),
                "--home", f"{h.lat:.9f},{h.lon:.9f},{h.alt:.3f},{h.heading:g}",
                "--serial0", f"udpclient:127.0.0.1:{self.port}"]
        return argv, {}

    def start(self) -> None:
        argv, extra_env = self.command()
        self.workdir.mkdir(parents=True, exist_ok=True)
        env = {**os.environ, **extra_env}
        parent = os.getpid()
        with open(self.log_path, "wb") as log:
            try:
                self.process = subprocess.Popen(
                    argv, cwd=self.workdir, env=env, stdin=subprocess.DEVNULL, stdout=log,
                    stderr=subprocess.STDOUT, start_new_session=True, preexec_fn=lambda: _tie_to_parent(parent))
            except OSError as err:
                raise InputError(f"cannot start {self.build.binary}: {err.strerror or err}") from None

    @property
    def pid(self) -> int | None:
        return self.process.pid if self.process is not None else None

    def returncode(self) -> int | None:
        """``None`` while it runs (or was never started)."""
        return self.process.poll() if self.process is not None else None

    def last_log_line(self) -> str:
        try:
            with open(self.log_path, "rb") as f:
                f.seek(0, os.SEEK_END)
                f.seek(max(0, f.tell() - 4096))
                tail = f.read().decode(errors="replace")
        except OSError:
            return "(no log)"
        lines = [_ANSI.sub("", line).strip() for line in tail.splitlines()]
        lines = [line for line in lines if line]
        return lines[-1] if lines else "(empty log)"

    def terminate(self) -> None:
        """Ask the whole group to exit (SIGTERM); :meth:`reap` finishes the stop."""
        if self.process is not None and self.process.poll() is None:
            _killpg(self.process.pid, signal.SIGTERM)

    def reap(self, deadline: float) -> None:
        """Wait for the exit until ``deadline`` (monotonic), then SIGKILL the group; always reaped.
        The group is killed even after a clean exit: whatever the leader forked and left behind."""
        proc = self.process
        if proc is None:
            return
        try:
            proc.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            _killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        _killpg(proc.pid, signal.SIGKILL)  # start_new_session: the group id is the leader's pid

    def stop(self, timeout: float = 5.0) -> None:
        self.terminate()
        self.reap(time.monotonic() + timeout)


def _killpg(pgid: int, sig: int) -> None:
    try:
        os.killpg(pgid, sig)
    except (ProcessLookupError, PermissionError):
        pass
