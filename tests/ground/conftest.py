"""Helpers for flights over real UDP on 127.0.0.1 against the mock autopilot.

Everything waits on conditions with generous timeouts: the machine running these may be a
noisy 2-core box, so no assertion is about speed.
"""
from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
MISSIONS = ROOT / "missions"
# Mission seconds per wall second. SCALE is for flights where `fly` (or the test) and the mock are
# two processes: N=8 at 4x costs about 1.1 cores between them. IN_PROCESS_SCALE is for flights where
# the flight and the mock share one process and so one core: at 4x that process needs a whole
# core (measured), falls behind its own clock on a busy host and flies on stale telemetry.
SCALE = 4.0
IN_PROCESS_SCALE = 2.0


def free_udp_base(count: int) -> int:
    """A base port with 2·count consecutive free UDP ports on 127.0.0.1."""
    from dgf_mav.link.ports import free_udp_block

    return free_udp_block(2 * count)


def dgf_mav(*args: str, timeout: float = 240.0) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.run([sys.executable, "-m", "dgf_mav.cli", *args], capture_output=True, text=True,
                          timeout=timeout, env=env, cwd=ROOT)


def metrics(out: Path) -> dict:
    return json.loads((out / "metrics.json").read_text())


@pytest.fixture
def mission_path():
    return lambda name: str(MISSIONS / name)


def udp_port_is_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind(("127.0.0.1", port))
            return True
        except OSError:
            return False
