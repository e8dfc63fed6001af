import asyncio
import shutil
import subprocess
import sys

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from dgf_mav.link.clock import ScaledClock
from dgf_mav.link.commands import CommandError, RetryPolicy
from dgf_mav.link.dialects import Mode
from dgf_mav.link.frames import Geodetic, MissionFrame
from dgf_mav.link.session import VehicleSession
from dgf_mav.link.telemetry import TelemetryTable
from dgf_mav.link.tlog import TlogWriter
from dgf_mav.link.transport import LossyTransport, MockTransport
from dgf_mav.link.urls import Endpoint

from .fake_vehicle import FakeVehicle

M = mavlink
EP = Endpoint("udpin", "127.0.0.1", 14540)
FAST = RetryPolicy(timeout=0.05, backoff=2.0, max_timeout=0.2, attempts=4, in_progress_timeout=1.0)


async def _session(vehicle: FakeVehicle, *, transport=None, tlog=None) -> tuple[VehicleSession, MockTransport]:
    mock = MockTransport(vehicle)
    session = VehicleSession(0, EP, transport=transport or mock, table=TelemetryTable(1), clock=ScaledClock(),
                             frame=MissionFrame(Geodetic(47.0, 8.0, 400.0)), retry=FAST, tlog=tlog)
    await session.open()
    mock.deliver(EP, vehicle.heartbeat())
    for _ in range(20):
        await asyncio.sleep(0)
    assert session.target == (1, 1)
    return session, mock


async def test_ack_is_matched_by_command_and_target() -> None:
    vehicle = FakeVehicle(script={M.MAV_CMD_COMPONENT_ARM_DISARM: [None]})  # never answers itself
    session, mock = await _session(vehicle)
    task = asyncio.create_task(session.arm())
    await asyncio.sleep(0.01)
    mock.deliver(EP, vehicle.ack(M.MAV_CMD_DO_SET_MODE, M.MAV_RESULT_ACCEPTED))  # other command
    mock.deliver(EP, vehicle.ack(M.MAV_CMD_COMPONENT_ARM_DISARM, M.MAV_RESULT_ACCEPTED, 42, 190))  # other GCS
    await asyncio.sleep(0.02)
    assert not task.done()
    mock.deliver(EP, vehicle.ack(M.MAV_CMD_COMPONENT_ARM_DISARM, M.MAV_RESULT_ACCEPTED))
    assert await task == M.MAV_RESULT_ACCEPTED
    assert session.commands.stray_acks == 2


async def test_retry_with_backoff_then_success_counts_confirmation() -> None:
    vehicle = FakeVehicle(script={M.MAV_CMD_DO_SET_MODE: [None, None, M.MAV_RESULT_ACCEPTED]})
    session, _ = await _session(vehicle)
    assert await session.set_mode(Mode.OFFBOARD) == M.MAV_RESULT_ACCEPTED
    assert vehicle.commands[M.MAV_CMD_DO_SET_MODE] == 3
    assert vehicle.confirmations == [0, 1, 2]
    sent = [m for m in vehicle.received if m.get_type() == "COMMAND_LONG"][0]
    assert (sent.param1, sent.param2, sent.param3) == (1.0, 6.0, 0.0)  # PX4 OFFBOARD


async def test_temporarily_rejected_is_retried_denied_is_final() -> None:
    vehicle = FakeVehicle(script={
        M.MAV_CMD_COMPONENT_ARM_DISARM: [M.MAV_RESULT_TEMPORARILY_REJECTED, M.MAV_RESULT_ACCEPTED],
        M.MAV_CMD_DO_SET_MODE: [M.MAV_RESULT_DENIED],
    })
    session, _ = await _session(vehicle)
    assert await session.arm() == M.MAV_RESULT_ACCEPTED
    with pytest.raises(CommandError, match="DO_SET_MODE refused: DENIED"):
        await session.set_mode(Mode.HOLD)
    assert vehicle.commands[M.MAV_CMD_DO_SET_MODE] == 1


async def test_in_progress_stops_resending_and_waits_for_the_final_ack() -> None:
    vehicle = FakeVehicle(script={M.MAV_CMD_NAV_TAKEOFF: [M.MAV_RESULT_IN_PROGRESS, None]})
    session, mock = await _session(vehicle)
    task = asyncio.create_task(session.takeoff(10.0))
    await asyncio.sleep(0.3)  # several ack timeouts: no resend while in progress
    assert vehicle.commands[M.MAV_CMD_NAV_TAKEOFF] == 1 and not task.done()
    mock.deliver(EP, vehicle.ack(M.MAV_CMD_NAV_TAKEOFF, M.MAV_RESULT_ACCEPTED))
    assert await task == M.MAV_RESULT_ACCEPTED


async def test_silence_fails_after_all_attempts_with_one_line() -> None:
    vehicle = FakeVehicle(script={M.MAV_CMD_COMPONENT_ARM_DISARM: [None]})
    session, _ = await _session(vehicle)
    with pytest.raises(CommandError) as err:
        await session.arm()
    assert "after 4 attempts (no COMMAND_ACK)" in str(err.value)
    assert vehicle.commands[M.MAV_CMD_COMPONENT_ARM_DISARM] == 4


async def test_commands_survive_a_lossy_transport() -> None:
    vehicle = FakeVehicle()
    mock = MockTransport(vehicle)
    lossy = LossyTransport(mock, loss=0.3, seed=3)
    session = VehicleSession(0, EP, transport=lossy, table=TelemetryTable(1), clock=ScaledClock(),
                             frame=MissionFrame(Geodetic(47.0, 8.0, 400.0)),
                             retry=RetryPolicy(timeout=0.03, attempts=12, max_timeout=0.05))
    await session.open()
    for _ in range(10):
        mock.deliver(EP, vehicle.heartbeat())
    await asyncio.sleep(0.01)
    for _ in range(10):
        assert await session.arm() == M.MAV_RESULT_ACCEPTED
    assert lossy.dropped > 0


async def test_telemetry_lands_in_the_table_and_reordering_is_ignored() -> None:
    vehicle = FakeVehicle()
    session, mock = await _session(vehicle)
    mock.deliver(EP, vehicle.local_position(1000, 1.0, 2.0, -3.0, 0.5))
    mock.deliver(EP, vehicle.local_position(980, 9.0, 9.0, 9.0))  # late, older sample
    await asyncio.sleep(0.01)
    np.testing.assert_allclose(session.table.local[0], [1.0, 2.0, -3.0])
    np.testing.assert_allclose(session.table.vel[0], [0.5, 0.0, 0.0])
    assert session.table.samples[0] == 1
    assert session.missing() == ["origin", "SYS_STATUS"]


async def test_tlog_is_read_by_mavlogdump(tmp_path) -> None:
    path = tmp_path / "flight.tlog"
    tlog = TlogWriter(path)
    vehicle = FakeVehicle()
    session, mock = await _session(vehicle, tlog=tlog)
    session.send_gcs_heartbeat()
    session.send_setpoint((1.0, 2.0, 0.0), (0.1, 0.0, 0.0))
    mock.deliver(EP, vehicle.local_position(1000, 1.0, 2.0, -3.0) + vehicle.local_position(1020, 1.1, 2.0, -3.0))
    await asyncio.sleep(0.01)
    tlog.close()
    script = shutil.which("mavlogdump.py")
    cmd = [script] if script else [sys.executable, "-m", "pymavlink.tools.mavlogdump"]
    out = subprocess.run(cmd + [str(path)], capture_output=True, text=True, timeout=60)
    lines = [line.split(": ", 1)[1] for line in out.stdout.splitlines() if ": " in line]
    kinds = [line.split(" ")[0] for line in lines]
    assert kinds.count("LOCAL_POSITION_NED") == 2
    assert "SET_POSITION_TARGET_LOCAL_NED" in kinds and "HEARTBEAT" in kinds
    setpoint = next(line for line in lines if line.startswith("SET_POSITION_TARGET_LOCAL_NED"))
    assert "type_mask : 3079" in setpoint and "vx : 1.0" in setpoint


async def test_a_vehicle_whose_clock_falls_behind_the_mission_is_an_event() -> None:
    """A SITL that cannot keep up with --speedup: its time_boot_ms advances at half the mission
    clock (here 20x wall, so 10 mission s pass in half a second)."""
    vehicle = FakeVehicle()
    mock = MockTransport(vehicle)
    events: list[tuple[str, dict]] = []
    clock = ScaledClock(20.0)
    session = VehicleSession(0, EP, transport=mock, table=TelemetryTable(1), clock=clock,
                             frame=MissionFrame(Geodetic(47.0, 8.0, 400.0)), retry=FAST,
                             on_event=lambda kind, data: events.append((kind, data)))
    await session.open()
    mock.deliver(EP, vehicle.heartbeat())
    t0 = clock.now()
    while clock.now() - t0 < 14.0:
        mock.deliver(EP, vehicle.local_position(int(1000 * (100.0 + 0.5 * (clock.now() - t0))), 0.0, 0.0, -10.0))
        await asyncio.sleep(0.005)
    slow = [data for kind, data in events if kind == "vehicle_clock_slow"]
    assert len(slow) == 1 and 0.4 <= slow[0]["rate"] <= 0.6, events
    assert session.table.samples[0] > 100  # its telemetry is still used: the event warns, it does not reject
