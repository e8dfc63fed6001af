"""Hostile datagrams during a flight, and MAVLink 2 signing against a third party.

The attacker is another process on another UDP source address (hostile.py); it knows the
ports and the vehicles' sysids, but not the signing key.
"""
from __future__ import annotations

import asyncio
import math
import socket

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from dgf_mav.flight.flight import FlightOptions
from dgf_mav.link.codec import MavCodec, SigningConfig
from mock_autopilot.swarm import MockSwarm

from .scenarios import N, hostile_sender, mission_time_reached, run_scenario, until

pytestmark = pytest.mark.slow
M = mavlink
KEY = "6b" * 32
WRONG = "c3" * 32


async def test_fuzzing_during_a_flight_is_rejected_counted_and_the_flight_succeeds(tmp_path) -> None:
    o = await run_scenario("fuzz", tmp_path / "run", during=hostile_sender(count=30000, rate=2500.0))
    m, link = o.metrics, o.metrics["link"]
    hostile = o.extra["hostile"]
    assert hostile["total"] == 30000
    assert hostile["replies"] == 0  # nothing we sent went to the attacker
    assert m["success"], {k: m[k] for k in ("passed", "collisions", "wall_crashes", "excluded")}
    assert m["collisions"] == 0 and o.safe_stop
    rejected = link["rejected"]
    for reason in ("non_finite", "position_range", "velocity_range", "time_jump"):
        assert rejected.get(reason, 0) > 100, rejected
    assert rejected.get("origin_moved_in_flight", 0) + rejected.get("origin_range", 0) > 0
    assert link["rx_dropped_crc"] > 0 and link["foreign_frames"] > 0 and link["stray_acks"] > 0
    assert link["peer_moves"] == 0
    assert 0 < len(link["foreign_vehicles"]) <= 16 * N  # reported, but never flooding the record
    assert o.record_kinds["telemetry_rejected"] >= 4


def _attacker_frames(sysid: int, key: str | None) -> list[bytes]:
    """Unsigned and wrong-key commands to a vehicle (disarm, mode change to Land)."""
    codec = MavCodec(sysid=255, compid=190, signing=SigningConfig.from_hex(key) if key else SigningConfig())
    mav = codec.mav
    return [codec.encode(mav.command_long_encode(sysid, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 21196, 0, 0, 0, 0, 0)),
            codec.encode(mav.command_long_encode(sysid, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 4, 6, 0, 0, 0, 0))]


def _forged_telemetry(sysid: int, key: str | None) -> list[bytes]:
    codec = MavCodec(sysid=sysid, compid=1, signing=SigningConfig.from_hex(key) if key else SigningConfig())
    return [codec.encode(codec.mav.local_position_ned_encode(t, 500.0, 500.0, -10.0, 0, 0, 0))
            for t in range(10_000, 10_200, 20)]


def signing_attack():
    async def during(swarm: MockSwarm, flight) -> dict:
        await until(mission_time_reached(flight, 5.0), 120, "mission time 5")
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind(("127.0.0.1", 0))
        sent = 0
        for _ in range(20):
            for i in range(swarm.count):
                for key in (None, WRONG):
                    for frame in _attacker_frames(i + 1, key):
                        sock.sendto(frame, ("127.0.0.1", swarm.local_port_base + i))
                        sent += 1
                    for frame in _forged_telemetry(i + 1, key):
                        sock.sendto(frame, ("127.0.0.1", flight.sessions[i].endpoint.port))
                        sent += 1
            await asyncio.sleep(0.05)
        armed_offboard = all(swarm.state(i).armed and swarm.state(i).mode_name == "OFFBOARD"
                             for i in range(swarm.count))
        sock.close()
        return {"sent": sent, "armed_offboard_after_attack": armed_offboard}
    return during


async def test_signed_flight_refuses_unsigned_and_wrong_key_commands_and_telemetry(tmp_path) -> None:
    signing = SigningConfig.from_hex(KEY)
    o = await run_scenario("signing", tmp_path / "run", swarm_kwargs={"signing": signing},
                           options={"signing": signing}, during=signing_attack())
    m, link = o.metrics, o.metrics["link"]
    assert o.extra["sent"] > 1000 and o.extra["armed_offboard_after_attack"]
    assert m["success"] and m["collisions"] == 0 and o.safe_stop
    # the vehicles refused every unsigned / wrong-key command ...
    mock_drops = sum(st.get("dropped_signature", 0) for st in o.extra["mock_stats"])
    assert mock_drops >= 20 * N * 4
    # ... and the controller every forged position (none got as far as the plausibility checks)
    assert link["rx_dropped_signature"] >= 20 * N * 20
    assert m["min_pair_distance_m"] > 2.0
    # the key never reaches the record, the events or the options' repr
    key_bytes = bytes.fromhex(KEY)
    for path in (tmp_path / "run").iterdir():
        data = path.read_bytes()
        if path.suffix != ".tlog":
            assert KEY.encode() not in data.lower() and key_bytes not in data, path.name
        else:
            assert key_bytes not in data
    assert KEY not in repr(FlightOptions(signing=signing)) and KEY not in str(o.events)
