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


async def test_forwarder_gives_each_vehicle_its_own_link_and_drops_the_station_unless_writable() -> None:
    import asyncio
    import socket

    from dgf_mav.errors import UrlError
    from dgf_mav.flight.forward import GcsForwarder, parse_forward_url

    station = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    station.bind(("127.0.0.1", 0))
    station.setblocking(False)
    url = f"udpout://127.0.0.1:{station.getsockname()[1]}"
    loop = asyncio.get_running_loop()
    relayed: list[tuple[int, bytes]] = []
    try:
        for writable in (False, True):
            async with GcsForwarder(url, 2, writable=writable, to_vehicle=lambda i, d: relayed.append((i, d))) as fwd:
                fwd.tap(0)(b"from vehicle 0")
                fwd.tap(1)(b"from vehicle 1")
                got = [await asyncio.wait_for(loop.sock_recvfrom(station, 100), 5) for _ in range(2)]
                assert sorted(d for d, _ in got) == [b"from vehicle 0", b"from vehicle 1"]
                by_data = {d: addr for d, addr in got}
                assert by_data[b"from vehicle 0"] != by_data[b"from vehicle 1"]  # one link per vehicle
                station.sendto(b"disarm!", by_data[b"from vehicle 1"])
                for _ in range(100):
                    if fwd.stats.from_station:
                        break
                    await asyncio.sleep(0.02)
                assert fwd.stats.from_station == 1
                assert (fwd.stats.dropped_readonly, fwd.stats.relayed) == ((0, 1) if writable else (1, 0))
        assert relayed == [(1, b"disarm!")]
    finally:
        station.close()
    for bad in ("tcp://127.0.0.1:14550", "udpin://0.0.0.0:14550", "udpout://127.0.0.1:14550-14551", "nonsense"):
        with pytest.raises(UrlError):
            parse_forward_url(bad)
