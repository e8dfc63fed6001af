"""Conformance with MAVProxy, a pymavlink-based GCS, driven headless through its stdin.

``--non-interactive`` makes MAVProxy ignore stdin, so the test keeps the normal console and
pipes commands in; MAVProxy prints what it sees (mode changes, ACKs, ARMED) on stdout.
"""
from __future__ import annotations

import asyncio
import shutil
import sys
import time

from mock_autopilot import MockSwarm
from tests.mock.conftest import FAST_BOOT


async def _read_until(proc: asyncio.subprocess.Process, needle: str, log: list[str], timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while not any(needle in line for line in log):
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            raise TimeoutError(f"MAVProxy never printed {needle!r}; output:\n" + "".join(log[-40:]))
        assert proc.stdout is not None
        try:
            line = await asyncio.wait_for(proc.stdout.readline(), remaining)
        except asyncio.TimeoutError:
            continue
        if not line:
            raise AssertionError("MAVProxy exited; output:\n" + "".join(log[-40:]))
        log.append(line.decode(errors="replace"))


async def test_mavproxy_sees_heartbeat_mode_and_arms(ports, tmp_path):
    base, local = ports(1)
    exe = shutil.which("mavproxy.py")
    cmd = [exe] if exe else [sys.executable, "-m", "MAVProxy.mavproxy"]
    async with MockSwarm(count=1, base_port=base, local_port_base=local, boot=FAST_BOOT) as swarm:
        proc = await asyncio.create_subprocess_exec(
            *cmd, f"--master=udpin:127.0.0.1:{base}", f"--state-basedir={tmp_path}",
            stdin=asyncio.subprocess.PIPE, stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.STDOUT,
            cwd=tmp_path,
        )
        log: list[str] = []
        try:
            await _read_until(proc, "Detected vehicle 1:1", log, 60)
            await _read_until(proc, "Mode LOITER", log, 30)  # PX4 AUTO.LOITER decoded by MAVProxy
            await swarm.wait_for(lambda: swarm.vehicles[0].ready(swarm.sim_time), timeout=10, what="ready")
            assert not swarm.vehicles[0].armed
            assert proc.stdin is not None
            proc.stdin.write(b"arm throttle\n")
            await proc.stdin.drain()
            await _read_until(proc, "COMPONENT_ARM_DISARM: ACCEPTED", log, 30)
            await _read_until(proc, "ARMED", log, 30)
            assert swarm.vehicles[0].armed
            proc.stdin.write(b"disarm\n")
            await proc.stdin.drain()
            await swarm.wait_for(lambda: not swarm.vehicles[0].armed, timeout=30, what="disarm")
        finally:
            if proc.returncode is None:
                proc.kill()
            await proc.wait()
