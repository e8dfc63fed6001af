"""``dgf-mav fly --connect ONE_URL --n N``: a swarm whose vehicles all talk to one UDP port.

Three mock autopilot processes (one vehicle each, their own source ports, system ids 2, 5,
8) all send to one port, the way ArduCopter SITL instances started with ``--serial0
udpclient:HOST:PORT`` do and the way a mavlink-router endpoint carries several system ids.
The flight must find every vehicle by its system id on that one socket and conduct each
through OFFBOARD, arming, climb and, on the operator's stop, Hold: every step needs commands
acknowledged by the right vehicle, so a mix-up of sysids or return addresses fails it. The
DGF outcome is not judged here (tests/ground does that on one vehicle per URL).
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dgf_mav.link.ports import free_udp_block

REPO = Path(__file__).resolve().parents[2]
MISSION = REPO / "missions" / "two_holes.yaml"
ORIGIN = "47.397742,8.545594,488.0"  # two_holes.yaml's origin
SYSIDS = (2, 5, 8)


def _events(path: Path) -> list[dict]:
    if not path.exists():
        return []
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            pass  # the line being written
    return out


@pytest.mark.long  # CI budget: real ArduCopter SITL on one port runs in tests/sitl/test_ardupilot_shared.py
@pytest.mark.timeout(200)
def test_three_vehicles_on_one_port_are_flown_and_held_each_by_its_sysid(tmp_path: Path) -> None:
    base = free_udp_block(4)
    port = base + 3
    mocks = []
    try:
        for k, sysid in enumerate(SYSIDS):
            spawn = tmp_path / f"spawn{k}.json"
            spawn.write_text(json.dumps([[-45.0, -8.0 + 8.0 * k]]))
            mocks.append(subprocess.Popen(
                [sys.executable, "-m", "mock_autopilot", "--count", "1", "--base-port", str(port),
                 "--local-port-base", str(base + k), "--no-gcs", "--positions", str(spawn), "--origin", ORIGIN,
                 "--sysids", str(sysid), "--watch-parent", str(os.getpid())],
                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        url = f"udpin://127.0.0.1:{port}"
        connect = ["--connect", url, "--n", "3"]  # the same as --connect URL?count=3 (tests/link/test_shared.py)
        out = tmp_path / "rec"
        fly = subprocess.Popen([sys.executable, "-m", "dgf_mav", "fly", str(MISSION), *connect, "--ready-timeout", "60",
                                "--out", str(out), "--quiet"], stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and fly.poll() is None:
            if any(e["kind"] == "start" for e in _events(out / "events.jsonl")):
                break
            time.sleep(0.5)
        fly.send_signal(signal.SIGINT)  # the operator's safe stop: Hold for every vehicle
        stdout, stderr = fly.communicate(timeout=60)
        events = _events(out / "events.jsonl")
        kinds = [e["kind"] for e in events]
        assert "start" in kinds, stderr[-2000:]
        assert sorted(e["sysid"] for e in events if e["kind"] == "discovered") == sorted(SYSIDS)
        assert [e["n"] for e in events if e["kind"] == "armed"] == [3]
        assert [e["vehicles"] for e in events if e["kind"] == "hold"] == [3], stderr[-2000:]
        assert not [e for e in events if e["kind"] in ("foreign_vehicle", "hold_failed", "sysid_collision")]
        urls = {e["url"] for e in events if e["kind"] == "vehicle_waiting"}
        assert urls == {f"{url}#{k}" for k in (1, 2, 3)}
    finally:
        for m in mocks:
            m.send_signal(signal.SIGTERM)
        for m in mocks:
            try:
                m.wait(10)
            except subprocess.TimeoutExpired:
                m.kill()
                m.wait()
