"""Telemetry plausibility in the session: absurd samples and clock jumps never reach the table."""
from __future__ import annotations

import asyncio
import math
import random

import numpy as np
import pytest

from dgf_mav.link.clock import ScaledClock
from dgf_mav.link.frames import Geodetic, MissionFrame
from dgf_mav.link.plausibility import VehicleClock, kinematics_problem
from dgf_mav.link.session import VehicleSession
from dgf_mav.link.telemetry import TelemetryTable
from dgf_mav.link.transport import MockTransport
from dgf_mav.link.urls import Endpoint
from tests.link.fake_vehicle import FakeVehicle

EP = Endpoint("udpin", "127.0.0.1", 14540)


@pytest.mark.parametrize("pos,vel,reason", [
    ((math.nan, 0, 0), (0, 0, 0), "non_finite"), ((0, 0, 0), (0, math.inf, 0), "non_finite"),
    ((1e9, 0, 0), (0, 0, 0), "position_range"), ((0, 0, 0), (150.0, 0, 0), "velocity_range"),
    ((900.0, -400.0, -10.0), (12.0, -3.0, 1.0), None)])
def test_kinematics(pos, vel, reason) -> None:
    assert kinematics_problem(pos, vel) == reason


def test_clock_ignores_lone_jumps_and_confirms_a_real_reboot() -> None:
    c = VehicleClock()
    assert c.check(100.0, 10.0) == "ok"
    assert c.check(100.02, 10.02) == "ok"
    assert c.check(100.01, 10.03) == "old"
    assert c.check(5_000_000.0, 10.04) == "jump"  # far future: would lock out the real stream
    assert c.check(0.1, 10.05) == "jump"  # near zero while the real stream lives
    assert c.check(0.12, 10.06) == "jump" and c.check(0.14, 10.07) == "jump"  # live stream: not quiet
    assert c.check(100.1, 10.1) == "ok"
    # reboot: the old clock stops, the new one streams after a boot pause; believed once it has
    # streamed steadily for 0.3 s
    verdicts = [c.check(0.6 + k * 0.02, 12.8 + k * 0.02) for k in range(20)]
    first = verdicts.index("reboot")
    assert set(verdicts[:first]) == {"jump"} and 0.3 <= first * 0.02 < 0.4
    assert set(verdicts[first + 1:]) == {"ok"}


def test_random_stamps_while_the_real_stream_is_late_are_not_a_reboot() -> None:
    # A fuzzer's near-zero and far-future stamps, 80 a second, through a 1.5 s gap of the
    # genuine stream (a loaded host): never a reboot or a resync, and the stream resumes. (With
    # "three in order, any spacing" 4 of these 6 seeds passed for a reboot.)
    for seed in range(6):
        rng = random.Random(seed)
        c = VehicleClock()
        for k in range(50):
            assert c.check(100.0 + k * 0.02, 10.0 + k * 0.02) == "ok"
        verdicts = set()
        for k in range(120):
            t = rng.uniform(0.0, 0.5) if rng.random() < 0.5 else rng.uniform(1e5, 4e6)
            verdicts.add(c.check(t, 11.0 + k * 0.0125))
        assert verdicts == {"jump"}, seed
        assert c.check(102.6, 12.6) == "ok"


async def test_session_rejects_counts_and_keeps_the_genuine_stream() -> None:
    vehicle = FakeVehicle()
    mock = MockTransport(vehicle)
    events: list[tuple[str, dict]] = []
    session = VehicleSession(0, EP, transport=mock, table=TelemetryTable(1), clock=ScaledClock(),
                             frame=MissionFrame(Geodetic(47.0, 8.0, 400.0)),
                             on_event=lambda k, d: events.append((k, d)))
    await session.open()
    mock.deliver(EP, vehicle.heartbeat())
    mock.deliver(EP, vehicle.local_position(5000, 1.0, 2.0, -3.0))
    for bad in (vehicle.local_position(5020, math.nan, 0, 0), vehicle.local_position(5020, 1e9, 0, 0),
                vehicle.local_position(5020, 0, 0, 0, 500.0), vehicle.local_position(4_000_000_000, 9, 9, 9),
                vehicle.local_position(3, 9, 9, 9)):
        mock.deliver(EP, bad)
    mock.deliver(EP, vehicle.local_position(5040, 1.1, 2.0, -3.0))
    intruder = FakeVehicle(sysid=9)
    mock.deliver(EP, intruder.heartbeat())
    mock.deliver(EP, intruder.local_position(5060, 50.0, 50.0, -3.0))
    for _ in range(30):
        await asyncio.sleep(0)
    np.testing.assert_allclose(session.table.local[0], [1.1, 2.0, -3.0])
    assert session.table.samples[0] == 2
    assert dict(session.rejected) == {"non_finite": 1, "position_range": 1, "velocity_range": 1, "time_jump": 2}
    assert session.foreign_frames == 2 and session.foreign_autopilots == {(9, 1)}
    kinds = [k for k, _ in events]
    assert kinds.count("telemetry_rejected") == 4 and kinds.count("foreign_vehicle") == 1
    # origin frozen in flight: a later origin that moves the vehicle is refused
    session.table.offset_known[0] = True
    session.origin_source = "gps_global_origin"
    session.freeze_origin()
    session._set_offset(np.array([500.0, 0.0, 0.0]), "gps_global_origin")
    np.testing.assert_allclose(session.table.offset[0], 0.0)
    assert session.rejected["origin_moved_in_flight"] == 1
