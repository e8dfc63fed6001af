"""Frames (local origin per vehicle, geodetic consistency), time scaling, and the CLI."""
from __future__ import annotations

import asyncio
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pymap3d
import pytest
from pymavlink.dialects.v20 import common as mavlink

from dgf_mav.core.spawn import spawn_positions
from dgf_mav.mission import load_mission
from mock_autopilot import MockSwarm
from tests.mock.conftest import FAST_BOOT

M = mavlink
REPO = Path(__file__).resolve().parents[2]
MISSION = REPO / "missions" / "two_holes.yaml"


async def test_local_origin_is_spawn_and_global_positions_differ_by_spacing(ports, client_factory):
    base, local = ports(3)
    origin = (47.397742, 8.545594, 488.0)
    async with MockSwarm(count=3, base_port=base, local_port_base=local, boot=FAST_BOOT, origin=origin):
        clients = [await client_factory(base + i, vehicle_port=local + i) for i in range(3)]
        gpis = []
        for i, c in enumerate(clients):
            lpos = await c.wait("LOCAL_POSITION_NED")
            assert abs(lpos.x) < 1e-6 and abs(lpos.y) < 1e-6, "each vehicle's local origin is its spawn"
            gpis.append(await c.wait("GLOBAL_POSITION_INT"))
            await c.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, target=i + 1)
            ggo = await c.wait("GPS_GLOBAL_ORIGIN")
            n, e, d = pymap3d.geodetic2ned(ggo.latitude / 1e7, ggo.longitude / 1e7, ggo.altitude / 1e3, *origin)
            assert (n, e, d) == pytest.approx((0.0, 6.0 * i, 0.0), abs=0.02)
        for i in (1, 2):
            n, e, _d = pymap3d.geodetic2ned(gpis[i].lat / 1e7, gpis[i].lon / 1e7, origin[2],
                                           gpis[0].lat / 1e7, gpis[0].lon / 1e7, origin[2])
            assert np.hypot(n, e) == pytest.approx(6.0 * i, abs=0.05)
            assert gpis[i].relative_alt == 0


async def test_spawn_from_mission_and_positions_in_mission_frame(ports, client_factory):
    mission = load_mission(MISSION)
    n = 4
    base, local = ports(n)
    sp = mission.swarm.spawn
    expected = spawn_positions(n, center=sp.center, radius=sp.radius, min_spacing=sp.min_spacing, seed=sp.seed)
    async with MockSwarm(count=n, base_port=base, local_port_base=local, boot=FAST_BOOT, mission=MISSION) as swarm:
        assert np.allclose(swarm.positions()[:, :2], expected)
        assert np.allclose(swarm.positions()[:, 2], 0.0)
        c = await client_factory(base + 3, vehicle_port=local + 3)
        gpi = await c.wait("GLOBAL_POSITION_INT")
        o = mission.origin
        north, east, _ = pymap3d.geodetic2ned(gpi.lat / 1e7, gpi.lon / 1e7, o.alt, o.lat, o.lon, o.alt)
        assert (north, east) == pytest.approx(tuple(expected[3]), abs=0.02)


async def test_time_scale_runs_simulated_time_faster(ports, client_factory):
    base, local = ports(1)
    async with MockSwarm(count=1, base_port=base, local_port_base=local, boot=FAST_BOOT, time_scale=5.0) as swarm:
        c = await client_factory(base, vehicle_port=local)
        first = await c.wait("LOCAL_POSITION_NED")
        w0, s0 = time.monotonic(), swarm.sim_time
        await asyncio.sleep(2.0)
        ratio = (swarm.sim_time - s0) / (time.monotonic() - w0)
        assert 4.5 <= ratio <= 5.2, f"simulated/wall = {ratio:.2f}"
        last = await c.wait("LOCAL_POSITION_NED", since=len(c.messages["LOCAL_POSITION_NED"]))
        t_first = c.messages["LOCAL_POSITION_NED"][0][0]
        wall = c.messages["LOCAL_POSITION_NED"][-1][0] - t_first
        stamps = (last.time_boot_ms - first.time_boot_ms) / 1000
        assert stamps / wall == pytest.approx(5.0, rel=0.15), "timestamps are simulated time"
        hb = c.messages["HEARTBEAT"]
        rate = (len(hb) - 1) / (hb[-1][0] - hb[0][0])
        assert rate == pytest.approx(5.0, rel=0.3), "1 Hz heartbeat in simulated time = 5 Hz wall"


def _cli(*args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mock_autopilot", *args], cwd=REPO, capture_output=True,
                          text=True, timeout=30, **kw)


@pytest.mark.parametrize(
    "args",
    [
        ["--count", "0"],
        ["--count", "two"],
        ["--time-scale", "-1"],
        ["--loss", "1.5"],
        ["--signing-key", "abc"],
        ["--origin", "1,2"],
        ["--spawn", "/nonexistent/mission.yaml"],
        ["--base-port", "65530", "--count", "10"],
    ],
)
def test_cli_bad_input_is_one_line_exit_2(args):
    result = _cli(*args)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mock-autopilot: error:"), result.stderr


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_cli_serves_and_exits_cleanly_on_signal(sig, ports):
    base, local = ports(2)
    proc = subprocess.Popen(
        [sys.executable, "-m", "mock_autopilot", "--count", "2", "--base-port", str(base),
         "--local-port-base", str(local), "--spawn", str(MISSION), "--lean", "--time-scale", "2", "--no-gcs"],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    import socket

    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", base + 1))
    sock.settimeout(15)
    try:
        data, addr = sock.recvfrom(2048)
        assert addr == ("127.0.0.1", local + 1)
        assert data[0] == 0xFD and data[5] == 2, "MAVLink 2 from sysid 2"
    finally:
        sock.close()
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=15)
    assert proc.returncode == 0, err
    assert "stopped" in out
    # Sockets are closed: the ports can be bound again.
    again = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    again.bind(("127.0.0.1", local))
    again.close()
