"""``mock-autopilot`` started on its own and flown with ``--connect``: the PX4 SITL way."""
import os
import signal
import socket
import subprocess
import sys
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from dgf_mav.link.codec import MavCodec

from .conftest import MISSIONS, ROOT, SCALE, free_udp_base, metrics

pytestmark = pytest.mark.slow
N = 8


class MockProcess:
    def __init__(self, mission: str, base: int) -> None:
        self.base = base
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "mock_autopilot", "--spawn", mission, "--count", str(N), "--profile", "ideal",
             "--base-port", str(base),
             "--local-port-base", str(base + N), "--time-scale", str(SCALE)],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)

    def stop(self) -> None:
        self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


def _fly(base: int, out, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "dgf_mav.cli", "fly", str(MISSIONS / "two_holes.yaml"), "--connect",
         f"udpin://127.0.0.1:{base}-{base + N - 1}", "--time-scale", str(SCALE), "--out", str(out),
         # URL handling on a known response (ideal mock, first-order predictor); flight quality on
         # the identified responses is the embedded-default test's and the SITL tier's
         "--predictor", "lag", *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
        env=dict(os.environ, PYTHONUNBUFFERED="1"))


@pytest.mark.long  # CI budget: --connect to a separately started swarm is flown in the SITL tier (mixed abort)
def test_separately_started_mock_flown_with_connect_urls(tmp_path) -> None:
    base = free_udp_base(N)
    mock = MockProcess(str(MISSIONS / "two_holes.yaml"), base)
    try:
        fly = _fly(base, tmp_path / "run")
        out, err = fly.communicate(timeout=240)
    finally:
        mock.stop()
    assert fly.returncode == 0, err
    m = metrics(tmp_path / "run")
    assert m["success"] and m["collisions"] == 0 and m["wall_crashes"] == 0 and m["max_hole_occupancy"] <= 1


def _listen(base: int, seconds: float) -> dict[int, dict]:
    """Bind the flight's ports after it exited and read what each vehicle now reports."""
    codec = MavCodec(sysid=254, compid=190)
    socks = []
    for i in range(N):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", base + i))
        s.settimeout(0.01)
        socks.append(s)
    seen: dict[int, dict] = {i: {} for i in range(N)}
    deadline = time.monotonic() + seconds
    try:
        while time.monotonic() < deadline:
            for i, s in enumerate(socks):
                try:
                    data = s.recv(4096)
                except (socket.timeout, BlockingIOError):
                    continue
                for msg in codec.decode(data):
                    seen[i][msg.get_type()] = msg
    finally:
        for s in socks:
            s.close()
    return seen


def test_sigint_leaves_every_vehicle_out_of_offboard_and_at_rest(tmp_path) -> None:
    base = free_udp_base(N)
    mock = MockProcess(str(MISSIONS / "two_holes.yaml"), base)
    try:
        fly = _fly(base, tmp_path / "run")
        deadline = time.monotonic() + 120
        lines = []
        for line in fly.stderr:  # plain log lines: not a TTY
            lines.append(line)
            if " start " in line:
                break
            assert time.monotonic() < deadline, "".join(lines)
        time.sleep(8.0 / SCALE)  # fly a little: vehicles are moving
        fly.send_signal(signal.SIGINT)
        out, err = fly.communicate(timeout=60)
        assert fly.returncode == 1, err
        assert "abort" in err and "Traceback" not in err
        time.sleep(3.0 / SCALE)  # let Hold brake
        seen = _listen(base, 2.0)
    finally:
        mock.stop()
    for i in range(N):
        hb, pos = seen[i].get("HEARTBEAT"), seen[i].get("LOCAL_POSITION_NED")
        assert hb is not None and pos is not None, f"vehicle {i} silent after the flight"
        assert hb.custom_mode == 0x03040000, f"vehicle {i} in mode 0x{hb.custom_mode:08x}"  # AUTO.LOITER
        assert hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        assert (pos.vx**2 + pos.vy**2 + pos.vz**2) ** 0.5 < 0.3
        assert pos.z < -5.0  # holding altitude
    m = metrics(tmp_path / "run")
    assert m["aborted"] == "SIGINT" and not m["success"]
