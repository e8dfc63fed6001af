"""The ground-station link, as PX4 SITL has it: every vehicle also streams to one GCS port.

MAVProxy (a real ground station) listens where QGroundControl would (a free port here, 14550
in real use) and must see every vehicle of the swarm by its sysid, and its commands must
reach the vehicle it targets while the offboard link keeps working.
"""
from __future__ import annotations

import asyncio
import shutil
import sys

from pymavlink.dialects.v20 import common as mavlink

from mock_autopilot import MockSwarm
from tests.mock.conftest import FAST_BOOT
from tests.mock.test_mavproxy import _read_until

M = mavlink
N = 3


async def test_mavproxy_on_the_gcs_port_sees_every_vehicle_and_commands_one(ports, client_factory, tmp_path):
    base, local = ports(N)
    gcs_port, _ = ports(1)
    exe = shutil.which("mavproxy.py")
    cmd = [exe] if exe else [sys.executable, "-m", "MAVProxy.mavproxy"]
    async with MockSwarm(count=N, base_port=base, local_port_base=local, boot=FAST_BOOT,
                         gcs_port=gcs_port, gcs_local_port_base=0) as swarm:
        offboard = await client_factory(base + 1, vehicle_port=local + 1)  # the controller's link of sysid 2
        proc = await asyncio.create_subprocess_exec(
            *cmd, f"--master=udpin:127.0.0.1:{gcs_port}", f"--state-basedir={tmp_path}",
            stdin=asyncio.subprocess.PIPE, stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.STDOUT,
            cwd=tmp_path,
        )
        log: list[str] = []
        try:
            for sysid in range(1, N + 1):
                await _read_until(proc, f"Detected vehicle {sysid}:1", log, 60)
            await swarm.wait_for(lambda: all(v.ready(swarm.sim_time) for v in swarm.vehicles), timeout=10,
                                 what="ready")
            assert proc.stdin is not None
            proc.stdin.write(b"vehicle 2\n")
            await proc.stdin.drain()
            await asyncio.sleep(1.0)
            proc.stdin.write(b"arm throttle\n")
            await proc.stdin.drain()
            await _read_until(proc, "COMPONENT_ARM_DISARM: ACCEPTED", log, 30)
            await swarm.wait_for(lambda: swarm.vehicles[1].armed, timeout=10, what="vehicle 2 armed by the GCS")
            assert not swarm.vehicles[0].armed and not swarm.vehicles[2].armed
            # The offboard link of the same vehicle sees what the GCS did.
            await offboard.wait("HEARTBEAT", lambda m: m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED, timeout=10)
            stats = [swarm.stats(i) for i in range(N)]
            assert all(s["gcs_tx_datagrams"] > 10 for s in stats)
            assert stats[1]["gcs_rx_datagrams"] > 0 and stats[1]["gcs_decoded"] > 0
        finally:
            if proc.returncode is None:
                proc.kill()
            await proc.wait()


async def test_gcs_link_streams_its_own_set_and_set_message_interval_stays_on_its_link(ports, client_factory):
    base, local = ports(1)
    gcs_port, _ = ports(1)
    async with MockSwarm(count=1, base_port=base, local_port_base=local, boot=FAST_BOOT,
                         gcs_port=gcs_port, gcs_local_port_base=0) as swarm:
        offboard = await client_factory(base, vehicle_port=local)
        await offboard.wait("HEARTBEAT")
        gcs_addr = swarm.gcs.transports[0].get_extra_info("sockname")
        gcs = await client_factory(gcs_port, vehicle_port=gcs_addr[1])
        await gcs.wait("HEARTBEAT")
        await asyncio.sleep(1.0)
        # PX4's normal (GCS) set has no HIGHRES_IMU; the onboard set streams it at 50 Hz.
        assert not gcs.messages.get("HIGHRES_IMU") and offboard.messages.get("HIGHRES_IMU")
        ack = await gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_HIGHRES_IMU, 100_000)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        await gcs.wait("HIGHRES_IMU", timeout=5)
        ack = await offboard.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_HIGHRES_IMU, -1)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        await asyncio.sleep(0.3)
        n_off, n_gcs = len(offboard.messages["HIGHRES_IMU"]), len(gcs.messages["HIGHRES_IMU"])
        await asyncio.sleep(1.0)
        assert len(offboard.messages["HIGHRES_IMU"]) == n_off, "turned off on the offboard link only"
        assert len(gcs.messages["HIGHRES_IMU"]) >= n_gcs + 5, "still 10 Hz on the GCS link"
