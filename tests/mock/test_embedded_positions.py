"""`dgf-mav fly`'s embedded mock is placed by a positions file in the run's out dir, not by the mission."""
from __future__ import annotations

import asyncio
import json
import socket
from pathlib import Path

import numpy as np
import pymap3d
import pytest
from pymavlink.dialects.v20 import common as mavlink

from dgf_mav.flight.embedded import POSITIONS_FILE, EmbeddedSwarm
from dgf_mav.mission import load_mission
from dgf_mav.mission.scenario import initial_positions

MISSION = Path(__file__).resolve().parents[2] / "missions" / "two_holes.yaml"


async def test_embedded_mock_gets_a_positions_file_and_stands_there(tmp_path):
    mission = load_mission(MISSION)
    expected = initial_positions(mission, n=3)
    async with EmbeddedSwarm(MISSION, 3, out_dir=tmp_path) as swarm:
        written = json.loads((tmp_path / POSITIONS_FILE).read_text())
        assert np.allclose(written, expected)
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind(("127.0.0.1", swarm.endpoints[2].port))
        sock.setblocking(False)
        loop = asyncio.get_running_loop()
        try:
            gpi = None
            async with asyncio.timeout(30):
                while gpi is None:
                    data = await loop.sock_recv(sock, 4096)
                    for msg in mavlink.MAVLink(None).parse_buffer(data) or []:
                        if msg.get_type() == "GLOBAL_POSITION_INT":
                            gpi = msg
        finally:
            sock.close()
        # Read once the mock has spoken: straight after the spawn the child may still be inside
        # execve, when /proc/PID/cmdline reads empty (seen once in CI).
        cmdline = Path(f"/proc/{swarm.process.pid}/cmdline").read_bytes().split(b"\0")
        assert b"--positions" in cmdline and b"--spawn" not in cmdline
    o = mission.origin
    north, east, _ = pymap3d.geodetic2ned(gpi.lat / 1e7, gpi.lon / 1e7, o.alt, o.lat, o.lon, o.alt)
    assert (north, east) == pytest.approx(tuple(expected[2]), abs=0.02)
