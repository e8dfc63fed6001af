"""``fly --forward``: MAVProxy, a real ground station, watches a mock flight through the mirror.

MAVProxy listens where QGroundControl would (``udpin`` on one port) and must see every
vehicle of the swarm under its own system id. What it sends back (its heartbeats, and a
``disarm`` typed at its console mid-flight) must not reach the vehicles of a read-only
mirror: the flight completes and the summary counts what was dropped.
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from tests.ground.conftest import MISSIONS, ROOT, metrics

pytestmark = [pytest.mark.slow, pytest.mark.timeout(240)]
N = 3


def free_udp_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Reader:
    def __init__(self, proc: subprocess.Popen) -> None:
        self.lines: list[str] = []
        threading.Thread(target=lambda: self.lines.extend(iter(proc.stdout.readline, "")), daemon=True).start()

    def wait_for(self, pattern: str, timeout: float) -> re.Match:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for line in list(self.lines):
                m = re.search(pattern, line)
                if m:
                    return m
            time.sleep(0.1)
        raise AssertionError(f"never saw {pattern!r}:\n" + "".join(self.lines[-40:]))


def test_mavproxy_sees_every_vehicle_and_cannot_command_a_read_only_mirror(tmp_path: Path) -> None:
    port = free_udp_port()
    exe = shutil.which("mavproxy.py")
    cmd = [exe] if exe else [sys.executable, "-m", "MAVProxy.mavproxy"]
    gcs = subprocess.Popen([*cmd, f"--master=udpin:127.0.0.1:{port}", f"--state-basedir={tmp_path}",
                            "--non-interactive"], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True, cwd=tmp_path)
    fly = subprocess.Popen([sys.executable, "-m", "dgf_mav.cli", "fly", str(MISSIONS / "two_holes.yaml"), "--n", str(N),
                            "--time-scale", "4", "--forward", f"udpout://127.0.0.1:{port}", "--out",
                            str(tmp_path / "rec"), "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                           text=True, cwd=ROOT, env=dict(os.environ, PYTHONUNBUFFERED="1"))
    seen, out = Reader(gcs), Reader(fly)
    try:
        for sysid in range(1, N + 1):
            seen.wait_for(rf"Detected vehicle {sysid}:1\b", 90)
        seen.wait_for(r"ARMED|Mode OFFBOARD|OFFBOARD", 90)  # it watches the flight, not just heartbeats
        assert gcs.stdin is not None
        gcs.stdin.write("disarm\n")  # a GCS operator's command: a read-only mirror must drop it
        gcs.stdin.flush()
        code = fly.wait(180)
    finally:
        for proc in (fly, gcs):
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    text = "".join(out.lines)
    assert code == 0, text[-2000:]
    assert metrics(tmp_path / "rec")["success"] is True
    m = re.search(r"forward: (\d+) datagrams to udpout://127.0.0.1:\d+; from the station (\d+), relayed (\d+), "
                  r"dropped \(read only\) (\d+)", text)
    assert m, text[-2000:]
    sent, received, relayed, dropped = map(int, m.groups())
    assert sent > 100 and received > 0 and relayed == 0 and dropped == received
