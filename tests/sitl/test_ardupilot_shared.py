"""Real ArduCopter SITL, three instances sending to one UDP port (``--serial0
udpclient:HOST:PORT``, as behind a telemetry radio or mavlink-router), flown over that one
port with ``fly --connect udpin://HOST:PORT --n 3`` (at ``--speedup 2`` / ``--time-scale 2``),
cold-started and with the default ``--ready-timeout``: the flight must find each vehicle by its system id, wait out the
ArduCopter boot (its EKF uses GPS after ~40 s), and conduct all three to Hold on the
operator's stop. Each step needs the right vehicle's acknowledgement, so a sysid or address
mix-up fails it.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.sitl.conftest import MISSIONS, pids_under

PORT = 14700  # outside the tier's 14540+i block
SYSIDS = (11, 12, 13)
SPEEDUP = 2  # the boot is mission time too (EKF on GPS after ~40 s of it): half the CI wait


def _events(path: Path) -> list[dict]:
    out = []
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:
                pass
    return out


@pytest.mark.sitl("ardupilot")
@pytest.mark.timeout(300)
def test_three_arducopters_on_one_port_cold_start_default_flags(tmp_path: Path, sitl_swarms) -> None:
    from dgf_mav.mission import load_mission
    from dgf_mav.sitl.builds import find_build
    from dgf_mav.sitl.plan import homes_for

    sitl_swarms.release()
    build = find_build("ardupilot", os.environ["DGF_ARDUPILOT_SITL"])  # archive or source-build layout
    binary, defaults = build.binary, build.data
    mission = MISSIONS / "two_holes.yaml"
    homes = homes_for(load_mission(mission).with_overrides(**{"swarm.count": 3}), 3)
    instances = []
    try:
        for k, (home, sysid) in enumerate(zip(homes, SYSIDS)):
            wd = tmp_path / f"i{k}"
            wd.mkdir()
            instances.append(subprocess.Popen(
                [str(binary), "--model", "+", "--speedup", str(SPEEDUP), "--defaults", str(defaults), f"-I{30 + k}",
                 "--sysid", str(sysid), "--home", f"{home.lat:.7f},{home.lon:.7f},{home.alt:.1f},0",
                 "--serial0", f"udpclient:127.0.0.1:{PORT}"],
                cwd=wd, stdin=subprocess.DEVNULL, stdout=(wd / "log").open("w"), stderr=subprocess.STDOUT))
        rec = tmp_path / "rec"
        fly = subprocess.Popen([sys.executable, "-m", "dgf_mav", "fly", str(mission), "--connect",
                                f"udpin://127.0.0.1:{PORT}", "--n", "3", "--time-scale", str(SPEEDUP),
                                "--out", str(rec), "--quiet"],
                               stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 200
        while time.monotonic() < deadline and fly.poll() is None:
            if any(e["kind"] == "start" for e in _events(rec / "events.jsonl")):
                break
            time.sleep(1.0)
        fly.send_signal(signal.SIGINT)
        _, stderr = fly.communicate(timeout=60)
        events = _events(rec / "events.jsonl")
        kinds = [e["kind"] for e in events]
        assert "start" in kinds, stderr[-2000:]
        assert sorted(e["sysid"] for e in events if e["kind"] == "discovered") == list(SYSIDS)
        ready = [e for e in events if e["kind"] == "ready"]
        assert ready and ready[0]["after_s"] > 0, "cold ArduCopter: the wait must have waited"
        assert [e["vehicles"] for e in events if e["kind"] == "hold"] == [3], stderr[-2000:]
        assert not [e for e in events if e["kind"] in ("foreign_vehicle", "hold_failed", "sysid_collision")]
        print(f"ardupilot x3 on one port: ready after {ready[0]['after_s']} s (default --ready-timeout)")
    finally:
        for p in instances:
            p.terminate()
        for p in instances:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
    assert pids_under(tmp_path) == []
