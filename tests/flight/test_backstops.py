"""Vehicle-side backstops: the failsafe parameters are read back over real MAVLink (PARAM_REQUEST_READ
→ PARAM_VALUE, PX4's byte-wise integers) from the mock, judged by the documented rule, reported
in metrics.json, and a vehicle whose failsafe would drop it inside the swarm is not armed."""
from __future__ import annotations

import asyncio

import pytest

from dgf_mav.errors import LinkError
from dgf_mav.flight.backstops import MAX_BLIND_S, judge
from dgf_mav.flight.flight import Flight, FlightOptions
from dgf_mav.link.params import decode_param
from dgf_mav.link.ports import free_udp_block
from dgf_mav.link.urls import Endpoint
from dgf_mav.mission import load_mission
from mock_autopilot.swarm import MockSwarm
from pymavlink.dialects.v20 import common as M

from .harness import MISSION, read_events

PX4_DEFAULTS = {"COM_OF_LOSS_T": 1.0, "COM_OBL_RC_ACT": 0, "NAV_DLL_ACT": 0, "MPC_XY_VEL_MAX": 12.0}


def test_px4_defaults_fly_with_one_warning_and_dangerous_values_are_refused() -> None:
    mission = load_mission(MISSION)
    assert judge("px4", {**PX4_DEFAULTS, "GF_ACTION": 2}, mission) == []
    rtl = judge("px4", {**PX4_DEFAULTS, "GF_ACTION": 2, "NAV_DLL_ACT": 2}, mission)
    assert [(x["param"], x["verdict"]) for x in rtl] == [("NAV_DLL_ACT", "warn")]
    assert judge("px4", PX4_DEFAULTS, mission)[-1] == {"param": "GF_ACTION", "value": None, "verdict": "unread",
                                                       "why": "not answered"}
    assert judge("px4", {**PX4_DEFAULTS, "COM_OBL_RC_ACT": 7}, mission)[0]["verdict"] == "refuse"
    assert judge("px4", {**PX4_DEFAULTS, "COM_OF_LOSS_T": MAX_BLIND_S + 1}, mission)[0]["verdict"] == "refuse"
    slow = judge("px4", {**PX4_DEFAULTS, "MPC_XY_VEL_MAX": 3.0, "NAV_DLL_ACT": 1, "GF_ACTION": 1}, mission)
    assert [(x["param"], x["verdict"]) for x in slow] == [("MPC_XY_VEL_MAX", "warn")]
    unread = judge("ardupilot", {"GUID_TIMEOUT": 3.0}, mission)
    assert {x["param"] for x in unread if x["verdict"] == "unread"} == {"FS_GCS_ENABLE", "WPNAV_SPEED", "FENCE_ENABLE"}


def test_bytewise_and_cast_integers_decode_to_the_same_value() -> None:
    import struct

    as_float = struct.unpack("<f", struct.pack("<i", 7))[0]
    assert decode_param(as_float, M.MAV_PARAM_TYPE_INT32, bytewise=True) == 7
    assert decode_param(7.0, M.MAV_PARAM_TYPE_INT32, bytewise=False) == 7
    assert decode_param(1.5, M.MAV_PARAM_TYPE_REAL32, bytewise=True) == 1.5


@pytest.mark.slow
@pytest.mark.timeout(120)
async def test_terminate_on_offboard_loss_is_read_back_and_refused_before_arming(tmp_path) -> None:
    mission = load_mission(MISSION)
    n = 2
    base = free_udp_block(2 * n)
    swarm = MockSwarm(count=n, base_port=base, local_port_base=base + n, mission=mission, time_scale=2.0)
    swarm.vehicles[1].params.values["COM_OBL_RC_ACT"] = 6  # terminate
    flight = Flight(mission, [Endpoint("udpin", "127.0.0.1", base + i) for i in range(n)],
                    options=FlightOptions(time_scale=2.0), out_dir=tmp_path / "run")
    async with swarm:
        with pytest.raises(LinkError, match="COM_OBL_RC_ACT=6") as info:
            await asyncio.wait_for(flight.run(), 90)
    assert info.value.exit_code == 3 and "vehicle 1" in str(info.value)
    b = flight.result["backstops"]
    read = {k: v for k, v in b["vehicles"][0]["params"].items() if k in PX4_DEFAULTS}
    assert read == PX4_DEFAULTS  # the mock's PX4 defaults, read over the wire
    # the fence went up to both (before the refusal), the autopilot holds it as a polygon
    assert b["fence"]["accepted"] == 2 and b["fence"]["results"] == ["MAV_MISSION_ACCEPTED"] * 2
    polys = [v.fence.polygons for v in swarm.vehicles]
    assert all(len(p) == 1 and len(p[0]) == b["fence"]["vertices"] >= 3 for p in polys)
    lat0 = mission.origin.lat
    assert all(abs(lat - lat0) < 0.01 for lat, _ in polys[0][0])
    assert b["vehicles"][1]["params"]["COM_OBL_RC_ACT"] == 6 and len(b["refused"]) == 1
    assert not flight.roster.in_flight.any()  # nobody was armed
    kinds = [e["kind"] for e in read_events(tmp_path / "run")]
    assert "param_unsafe" in kinds and "armed" not in kinds
