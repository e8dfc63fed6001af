"""Launcher planning without running anything: build layouts, autopilot lists, homes, heartbeats."""
from __future__ import annotations

import stat
from pathlib import Path

import numpy as np
import pymap3d
import pytest
from pymavlink.dialects.v20 import common as mavlink

from dgf_mav.errors import InputError
from dgf_mav.link.codec import MavCodec, SigningConfig
from dgf_mav.mission import load_mission
from dgf_mav.mission.scenario import initial_positions
from dgf_mav.sitl import find_build, homes_for, parse_autopilots, plan_swarm
from dgf_mav.sitl.plan import cpu_warning
from dgf_mav.sitl.instance import Home, Instance
from dgf_mav.sitl.swarm import has_heartbeat
from tests.sitl.conftest import MISSIONS

MISSION = load_mission(MISSIONS / "two_holes.yaml")


def _exe(path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("#!/bin/sh\n")
    path.chmod(path.stat().st_mode | stat.S_IXUSR)


@pytest.mark.parametrize("binary,data", [
    ("px4/bin/px4", "px4/etc"),
    ("build/px4_sitl_default/bin/px4", "build/px4_sitl_default/etc"),
])
def test_px4_archive_and_source_build_layouts(tmp_path: Path, binary: str, data: str) -> None:
    _exe(tmp_path / binary)
    (tmp_path / data).mkdir(parents=True)
    build = find_build("px4", tmp_path)
    assert build.binary == (tmp_path / binary).resolve() and build.data == (tmp_path / data).resolve()


@pytest.mark.parametrize("binary,data", [
    ("ardupilot/bin/arducopter", "ardupilot/copter.parm"),
    ("build/sitl/bin/arducopter", "Tools/autotest/default_params/copter.parm"),
])
def test_ardupilot_archive_and_source_build_layouts(tmp_path: Path, binary: str, data: str) -> None:
    _exe(tmp_path / binary)
    (tmp_path / data).parent.mkdir(parents=True, exist_ok=True)
    (tmp_path / data).write_text("FRAME_CLASS 1\n")
    build = find_build("ardupilot", tmp_path)
    assert build.binary.name == "arducopter" and build.data.name == "copter.parm"


def test_binary_without_its_data_is_refused(tmp_path: Path) -> None:
    _exe(tmp_path / "ardupilot/bin/arducopter")
    with pytest.raises(InputError, match="copter.parm"):
        find_build("ardupilot", tmp_path)


@pytest.mark.parametrize("text,count,expected", [
    (None, None, ["px4"] * 8),
    ("ardupilot", 3, ["ardupilot"] * 3),
    ("px4,ardupilot,px4", None, ["px4", "ardupilot", "px4"]),
    ("px4:2,ardupilot:3", None, ["px4"] * 2 + ["ardupilot"] * 3),
])
def test_autopilot_lists(text, count, expected) -> None:
    available = ["px4", "ardupilot"] if text else ["px4"]
    assert parse_autopilots(text, count, available, 8) == expected


@pytest.mark.parametrize("text,count,message", [
    ("px4:2,ardupilot:2", 3, "lists 4 vehicles but the swarm has 3"),
    ("gazebo", None, "unknown autopilot"),
    ("px4:x", None, "must be an integer"),
    ("px4:0", None, "at least 1"),
])
def test_bad_autopilot_lists(text, count, message) -> None:
    with pytest.raises(InputError, match=message):
        parse_autopilots(text, count, ["px4", "ardupilot"], 8)


def test_flags_win_over_the_environment(tmp_path: Path) -> None:
    for root in ("a", "b"):
        _exe(tmp_path / root / "px4/bin/px4")
        (tmp_path / root / "px4/etc").mkdir()
        _exe(tmp_path / root / "ardupilot/bin/arducopter")
        (tmp_path / root / "ardupilot/copter.parm").write_text("")
    env = {"DGF_PX4_SITL": str(tmp_path / "b"), "DGF_ARDUPILOT_SITL": str(tmp_path / "b")}
    plan = plan_swarm(MISSION, px4=str(tmp_path / "a"), ardupilot=None, autopilot=None, count=None, environ=env)
    assert plan.autopilots == ["px4"] * 8 and plan.builds["px4"].binary.is_relative_to(tmp_path / "a")
    mixed = plan_swarm(MISSION, px4=None, ardupilot="", autopilot="px4:1,ardupilot:1", count=None, environ=env)
    assert mixed.builds["ardupilot"].binary.is_relative_to(tmp_path / "b")  # "--ardupilot" alone: from the env
    with pytest.raises(InputError, match="both given"):
        plan_swarm(MISSION, px4=None, ardupilot=None, autopilot=None, count=None, environ=env)
    fast = plan_swarm(MISSION, px4=None, ardupilot=None, autopilot="px4:1,ardupilot:1", count=None, speedup=2,
                      environ=env)
    assert fast.speedup == 2  # PX4 SIH speeds up too (PX4_SIM_SPEED_FACTOR), so a mixed swarm may


def test_homes_are_the_spawn_points_through_the_mission_origin() -> None:
    homes = homes_for(MISSION, 8)
    o = MISSION.origin
    back = np.array([pymap3d.geodetic2ned(h.lat, h.lon, h.alt, o.lat, o.lon, o.alt)[:2] for h in homes])
    np.testing.assert_allclose(back, initial_positions(MISSION, 8), atol=1e-3)
    assert all(h.alt == o.alt for h in homes)


def test_instance_command_lines(tmp_path: Path) -> None:
    _exe(tmp_path / "px4/bin/px4")
    (tmp_path / "px4/etc").mkdir()
    _exe(tmp_path / "ardupilot/bin/arducopter")
    (tmp_path / "ardupilot/copter.parm").write_text("")
    home = Home(47.1, 8.2, 400.0)
    px4_argv, px4_env = Instance(3, find_build("px4", tmp_path), home, tmp_path / "w").command()
    assert px4_argv[1:3] == ["-i", "3"] and px4_env["PX4_HOME_LAT"].startswith("47.1")
    assert "PX4_SIM_SPEED_FACTOR" not in px4_env  # real time unless asked
    _, fast_env = Instance(3, find_build("px4", tmp_path), home, tmp_path / "w", speedup=2).command()
    assert fast_env["PX4_SIM_SPEED_FACTOR"] == "2"
    ap_argv, _ = Instance(5, find_build("ardupilot", tmp_path), home, tmp_path / "w", speedup=4).command()
    assert "--sysid" in ap_argv and ap_argv[ap_argv.index("--sysid") + 1] == "6"
    assert ap_argv[ap_argv.index("--serial0") + 1] == "udpclient:127.0.0.1:14545"
    assert ap_argv[ap_argv.index("--speedup") + 1] == "4"


@pytest.mark.parametrize("signed", [False, True])
def test_heartbeat_found_in_real_frames(signed: bool) -> None:
    signing = SigningConfig(key=bytes(range(32))) if signed else SigningConfig()
    codec = MavCodec(sysid=1, compid=1, signing=signing)
    status = codec.encode(mavlink.MAVLink_sys_status_message(0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0))
    beat = codec.encode(mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3))
    assert not has_heartbeat(status)
    assert has_heartbeat(status + beat)  # after another frame in the same datagram
    assert has_heartbeat(b"\x00junk" + beat)
    assert not has_heartbeat(beat[:5])


def test_a_swarm_too_heavy_for_the_cpu_is_warned_about(tmp_path: Path) -> None:
    _exe(tmp_path / "px4/bin/px4")
    (tmp_path / "px4/etc").mkdir()
    env = {"DGF_PX4_SITL": str(tmp_path)}
    light = plan_swarm(MISSION, px4=None, ardupilot=None, autopilot=None, count=8, environ=env)
    heavy = plan_swarm(MISSION, px4=None, ardupilot=None, autopilot=None, count=8, speedup=2, environ=env)
    assert cpu_warning(light, cores=2) is None
    warning = cpu_warning(heavy, cores=2)
    assert warning is not None and "8 SITL instances at 2x" in warning and "2 cores" in warning
