"""A real MQTT broker per test: mosquitto when installed, else the pure-Python amqtt broker.

The broker runs as a separate process on a free port so a test can kill it (as a crashed
broker would die) and start it again on the same port. In CI mosquitto is required: falling
back silently there would hide that the tests no longer run against the broker we document.
"""
from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Iterator

import pytest

MOSQUITTO = shutil.which("mosquitto") or ("/usr/sbin/mosquitto" if os.access("/usr/sbin/mosquitto", os.X_OK) else None)
if os.environ.get("DGF_TEST_BROKER") == "amqtt":  # exercise the fallback on a machine that has mosquitto
    MOSQUITTO = None
MOSQUITTO_PASSWD = shutil.which("mosquitto_passwd") or (
    "/usr/bin/mosquitto_passwd" if os.access("/usr/bin/mosquitto_passwd", os.X_OK) else None)


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


class Broker:
    """One broker process; ``kill()`` and ``start()`` keep the port."""

    def __init__(self, workdir: Path, *, users: dict[str, str] | None = None) -> None:
        self.workdir = workdir
        self.port = free_port()
        self.users = users
        self.kind = "mosquitto" if MOSQUITTO else "amqtt"
        self.proc: subprocess.Popen[bytes] | None = None
        self._log = open(workdir / f"{self.kind}.log", "ab")
        self._cmd = self._prepare()

    def _prepare(self) -> list[str]:
        if self.kind == "mosquitto":
            lines = [f"listener {self.port} 127.0.0.1", "persistence false", "log_dest stderr",
                     "log_type error", "log_type warning", "log_type notice"]
            if os.geteuid() == 0:
                lines.append("user root")  # else it drops to 'mosquitto', who cannot read tmp_path
            if self.users is None:
                lines.append("allow_anonymous true")
            else:
                passwd = self.workdir / "passwd"
                passwd.write_text("")
                for user, password in self.users.items():
                    subprocess.run([MOSQUITTO_PASSWD, "-b", str(passwd), user, password], check=True,
                                   capture_output=True)
                passwd.chmod(0o600)
                lines += ["allow_anonymous false", f"password_file {passwd}"]
            conf = self.workdir / "mosquitto.conf"
            conf.write_text("\n".join(lines) + "\n")
            return [MOSQUITTO, "-c", str(conf)]
        if self.users is not None:
            pytest.skip("authentication tests need mosquitto (apt-get install mosquitto)")
        conf = self.workdir / "amqtt.yaml"
        conf.write_text(
            "listeners:\n  default:\n    type: tcp\n"
            f"    bind: 127.0.0.1:{self.port}\n"
            "plugins:\n  amqtt.plugins.authentication.AnonymousAuthPlugin:\n    allow_anonymous: true\n"
        )
        return [sys.executable, "-c", "from amqtt.scripts.broker_script import main; main()", "-c", str(conf)]

    @property
    def url(self) -> str:
        return f"mqtt://127.0.0.1:{self.port}"

    def url_for(self, user: str, password: str) -> str:
        return f"mqtt://{user}:{password}@127.0.0.1:{self.port}"

    def start(self, timeout: float = 15.0) -> None:
        assert self.proc is None or self.proc.poll() is not None
        self.proc = subprocess.Popen(self._cmd, stdout=self._log, stderr=self._log)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"{self.kind} exited with {self.proc.returncode}; see {self._log.name}")
            try:
                with socket.create_connection(("127.0.0.1", self.port), timeout=0.2):
                    return
            except OSError:
                time.sleep(0.05)
        raise RuntimeError(f"{self.kind} did not listen on port {self.port} within {timeout} s")

    def kill(self) -> None:
        """SIGKILL, like a broker host losing power: no DISCONNECT, no clean close."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=10)

    def close(self) -> None:
        self.kill()
        self._log.close()


def _require_mosquitto_in_ci() -> None:
    if os.environ.get("CI") and not MOSQUITTO:
        pytest.fail("CI is set but mosquitto is not installed (apt-get install mosquitto); "
                    "MQTT tests must run against mosquitto in CI", pytrace=False)


@pytest.fixture
def broker(tmp_path: Path) -> Iterator[Broker]:
    _require_mosquitto_in_ci()
    server = Broker(tmp_path)
    server.start()
    try:
        yield server
    finally:
        server.close()


@pytest.fixture
def auth_broker(tmp_path: Path) -> Iterator[Broker]:
    _require_mosquitto_in_ci()
    server = Broker(tmp_path, users={"pilot": "s3cret"})
    server.start()
    try:
        yield server
    finally:
        server.close()
