"""ArduCopter readiness on the wire while it boots, and the simulator-truth messages.

The order and the signals are those of real ArduCopter SITL (cold start): EKF origin set,
then the pre-arm-check health bit, then "EKF3 IMU0 is using GPS" with EKF_STATUS_REPORT
gaining the horizontal-position flags; GUIDED itself is accepted while disarmed; arming in it waits for position. Decoded here with
pymavlink's ardupilotmega dialect (SIMSTATE, AHRS2 and EKF_STATUS_REPORT are not in common).
"""
from __future__ import annotations

import asyncio
import time
from collections import defaultdict

import pymap3d
import pytest
from pymavlink.dialects.v20 import ardupilotmega as apm

from mock_autopilot import BootTiming, MockSwarm

M = apm
GUIDED = 4
PREARM = M.MAV_SYS_STATUS_PREARM_CHECK
EKF_POS = M.EKF_POS_HORIZ_ABS | M.EKF_POS_HORIZ_REL


class _Client(asyncio.DatagramProtocol):
    def __init__(self) -> None:
        self.log: list[tuple[float, apm.MAVLink_message]] = []
        self.by_type: dict[str, list[apm.MAVLink_message]] = defaultdict(list)
        self.out = apm.MAVLink(None, srcSystem=245, srcComponent=190)
        self.transport: asyncio.DatagramTransport | None = None
        self.vehicle: tuple[str, int] | None = None

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:  # type: ignore[override]
        self.vehicle = addr
        for msg in apm.MAVLink(None).parse_buffer(data) or []:
            self.log.append((time.monotonic(), msg))
            self.by_type[msg.get_type()].append(msg)

    def send(self, msg: apm.MAVLink_message) -> None:
        assert self.transport is not None and self.vehicle is not None
        self.transport.sendto(msg.pack(self.out), self.vehicle)
        self.out.seq = (self.out.seq + 1) % 256

    def interval(self, msgid: int, hz: float) -> None:
        self.send(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msgid, 1e6 / hz, 0, 0, 0, 0, 0))

    async def wait(self, what: str, cond, timeout: float = 20.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for _t, msg in self.log:
                if cond(msg):
                    return msg
            await asyncio.sleep(0.02)
        raise TimeoutError(f"no {what} within {timeout} s")


async def _start(ports, **kw):
    base, local = ports(1)
    swarm = MockSwarm(count=1, base_port=base, local_port_base=local, autopilot="ardupilot", time_scale=2.0, **kw)
    await swarm.start()
    loop = asyncio.get_running_loop()
    transport, client = await loop.create_datagram_endpoint(_Client, local_addr=("127.0.0.1", base))
    client.transport = transport  # type: ignore[assignment]
    await client.wait("HEARTBEAT", lambda m: m.get_type() == "HEARTBEAT")
    return swarm, client, transport


def _first(client: _Client, cond) -> int:
    return next(k for k, (_t, m) in enumerate(client.log) if cond(m))


async def test_readiness_signals_come_in_arducopters_order_and_arming_in_guided_only_after_gps(ports):
    swarm, c, transport = await _start(ports, boot=BootTiming(telemetry=0.05, heartbeat=0.1, ready=6.0))
    try:
        for msgid in (M.MAVLINK_MSG_ID_SYS_STATUS, M.MAVLINK_MSG_ID_GPS_RAW_INT, M.MAVLINK_MSG_ID_EKF_STATUS_REPORT):
            c.interval(msgid, 4)
        c.send(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, GUIDED, 0, 0, 0, 0, 0))
        ack = await c.wait("DO_SET_MODE ack", lambda m: m.get_type() == "COMMAND_ACK" and m.command == 176)
        assert ack.result == M.MAV_RESULT_ACCEPTED, "disarmed, ArduCopter takes GUIDED without position"
        refused = 0
        while True:  # a ground station retrying the arming while the estimator converges
            n = len(c.by_type["COMMAND_ACK"])
            c.send(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
            ack = await c.wait("ARM ack", lambda m: m.get_type() == "COMMAND_ACK" and m.command == 400
                               and c.by_type["COMMAND_ACK"].index(m) >= n)
            if ack.result == M.MAV_RESULT_ACCEPTED:
                break
            refused += 1
            await asyncio.sleep(0.25)
        assert refused >= 3
        refusals = {m.text for m in c.by_type["STATUSTEXT"] if m.text.startswith("Arm: ")}
        assert "Arm: Need Position Estimate" in refusals and "Arm: AHRS: waiting for home" in refusals
        guided_at = len(c.log)
        texts = [m.text for _t, m in c.log if m.get_type() == "STATUSTEXT"]
        assert texts.index("EKF3 IMU0 origin set") < texts.index("EKF3 IMU0 is using GPS")
        assert any(t.startswith("Field Elevation Set") for t in texts)
        origin = _first(c, lambda m: m.get_type() == "STATUSTEXT" and m.text == "EKF3 IMU0 origin set")
        prearm = _first(c, lambda m: m.get_type() == "SYS_STATUS" and m.onboard_control_sensors_health & PREARM)
        using_gps = _first(c, lambda m: m.get_type() == "STATUSTEXT" and m.text == "EKF3 IMU0 is using GPS")
        ekf_pos = _first(c, lambda m: m.get_type() == "EKF_STATUS_REPORT" and m.flags & EKF_POS == EKF_POS)
        assert origin < using_gps <= prearm <= guided_at and ekf_pos <= guided_at  # in GUIDED: needs position
        flags = [m.flags for m in c.by_type["EKF_STATUS_REPORT"]]
        changes = [f for k, f in enumerate(flags) if k == 0 or f != flags[k - 1]]
        assert changes == [0x400, 0x0, 0xA7, 0x33F], [hex(f) for f in changes]  # as real SITL, in order
        fixes = [(m.fix_type, m.satellites_visible) for m in c.by_type["GPS_RAW_INT"]]
        assert fixes[0] == (M.GPS_FIX_TYPE_NO_GPS, 0) and fixes[-1] == (M.GPS_FIX_TYPE_RTK_FIXED, 10)
        assert all(a[0] <= b[0] for a, b in zip(fixes, fixes[1:])), "the fix only improves while it boots"
        states = [m.system_status for m in c.by_type["HEARTBEAT"]]
        assert states[0] == M.MAV_STATE_BOOT and M.MAV_STATE_STANDBY in states
    finally:
        transport.close()
        await swarm.stop()


async def test_simstate_is_truth_ahrs2_the_estimate_and_a_group_request_overrides_intervals(ports):
    swarm, c, transport = await _start(ports, boot=BootTiming(telemetry=0.05, heartbeat=0.1, ready=0.2),
                                       gps_noise=2.0, seed=3)
    try:
        c.interval(M.MAVLINK_MSG_ID_SIMSTATE, 10)
        c.interval(M.MAVLINK_MSG_ID_AHRS2, 10)
        await asyncio.sleep(3.0)  # let the GPS-like wander build up
        sim, ahrs = c.by_type["SIMSTATE"][-1], c.by_type["AHRS2"][-1]
        lat, lon, _alt = swarm.frames.spawn_lla[0]
        n_true, e_true, _ = pymap3d.geodetic2ned(sim.lat / 1e7, sim.lng / 1e7, 0, lat, lon, 0)
        n_est, e_est, _ = pymap3d.geodetic2ned(ahrs.lat / 1e7, ahrs.lng / 1e7, 0, lat, lon, 0)
        assert (n_true, e_true) == pytest.approx((0.0, 0.0), abs=0.02), "on the ground at its spawn"
        assert abs(n_est - n_true) + abs(e_est - e_true) > 0.05, "the estimate wanders, the truth does not"
        # REQUEST_DATA_STREAM EXTRA1 at 2 Hz replaces the 10 Hz asked per message (as measured).
        c.send(M.MAVLink_request_data_stream_message(1, 1, M.MAV_DATA_STREAM_EXTRA1, 2, 1))
        await asyncio.sleep(0.5)
        n0, t0 = len(c.by_type["SIMSTATE"]), swarm.sim_time
        await asyncio.sleep(2.0)
        per_s = (len(c.by_type["SIMSTATE"]) - n0) / (swarm.sim_time - t0)  # per simulated second
        assert 1.0 < per_s < 4.0, per_s  # 2 Hz now, not 10
        assert c.by_type["ATTITUDE"], "ATTITUDE is in EXTRA1 too"
    finally:
        transport.close()
        await swarm.stop()
