"""A mixed swarm, 4 real PX4 + 4 real ArduCopter in one flight, started separately with
``dgf-mav sitl`` and flown with ``fly --connect``; then the operator's abort and a ``kill -9``
of ``fly`` against the same swarm, checked by an independent observer on simulator truth.

The abort and the kill share one swarm (a cold ArduCopter needs 30-45 s before GUIDED) and run
in file order: the abort leaves it holding (the observer lands it after), the kill hands it to
its failsafes (the swarm is discarded after). They run at 2x (PX4 SIH's PX4_SIM_SPEED_FACTOR,
ArduCopter's --speedup; ``fly --time-scale 2``): 4 PX4 + 4 ArduCopter at 2x take ~1.3 of the
2 cores, and waits and holds are judged in the vehicles' seconds. The full flight is in the
long tier at 1x: at 2x inside a CI run two real ArduCopters collided behind a hole. Their
truth shows why: for ~6 s they advanced 0.5-1.2 m per mission second while reporting 1.8 m/s
(ArduCopter SITL behind its 2x schedule), then 1.1-1.5 m per 0.1 mission second (catching up),
faster than any setpoint could act. Two 2x flights on a quiet machine were clean (40.5 and
53.4 s, truth 3.96 and 4.03 m).
"""
from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest
from pymavlink import mavutil

from dgf_mav.mission import load_mission
from dgf_mav.record import read_record
from tests.sitl.conftest import (
    MISSIONS,
    assert_flight_succeeded,
    fly,
    metric_line,
    read_metrics,
    start_fly,
    wait_for_event,
)
from tests.sitl.probe import ARDUPILOT_HOLD, PX4_HOLD, PX4_OFFBOARD_MAIN, observe, px4_main_mode

MISSION = MISSIONS / "two_holes.yaml"
AUTOPILOTS = "px4:4,ardupilot:4"
SPEEDUP = 2.0
READY = ("--ready-timeout", "150", "--time-scale", f"{SPEEDUP:g}")
HOLD_WAIT_S = 10.0
_origin = load_mission(MISSION).origin
ORIGIN = (_origin.lat, _origin.lon, _origin.alt)


def _swarm(sitl_swarms):
    return sitl_swarms.get(AUTOPILOTS, 8, MISSION, speedup=SPEEDUP)


def _land(ports: list[int], timeout: float = 90.0) -> None:
    """Land every vehicle still armed (MAV_CMD_NAV_LAND) and wait until all are disarmed, so
    the next flight starts from the ground. One already disarmed gets no command: a PX4 told
    to land on the ground stays in Land mode."""
    conns = [mavutil.mavlink_connection(f"udpin:127.0.0.1:{p}", source_system=254, source_component=191,
                                        dialect="common") for p in ports]
    try:
        armed = {}
        for i, c in enumerate(conns):
            hb = c.wait_heartbeat(timeout=15)
            assert hb is not None, f"no heartbeat on udp {ports[i]}"
            armed[i] = bool(hb.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        deadline = time.monotonic() + timeout
        next_send = 0.0
        while any(armed.values()) and time.monotonic() < deadline:
            if time.monotonic() >= next_send:
                next_send = time.monotonic() + 2.0
                for i, c in enumerate(conns):
                    if armed[i]:
                        c.mav.command_long_send(c.target_system, c.target_component, 21, 0, 0, 0, 0, 0, 0, 0, 0)
            for i, c in enumerate(conns):
                while (msg := c.recv_match(type="HEARTBEAT", blocking=False)) is not None:
                    if msg.get_srcSystem() == c.target_system and msg.type != mavutil.mavlink.MAV_TYPE_GCS:
                        armed[i] = bool(msg.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            time.sleep(0.05)
        assert not any(armed.values()), f"still armed after {timeout:g} s: {[i for i, a in armed.items() if a]}"
    finally:
        for c in conns:
            c.close()


@pytest.mark.sitl("px4", "ardupilot")
@pytest.mark.long
@pytest.mark.timeout(480)
def test_mixed_4_px4_4_ardupilot_two_holes(tmp_path: Path, sitl_swarms) -> None:
    swarm = sitl_swarms.get(AUTOPILOTS, 8, MISSION)  # real time: see the module's docstring
    rec = tmp_path / "rec"
    r = fly(str(MISSION), "--connect", swarm.url, "--ready-timeout", "150", "--land", "--out", str(rec), "--quiet",
            timeout=450)
    m = read_metrics(rec)
    print(metric_line("mixed 4 px4 + 4 ardupilot two_holes", m))
    assert_flight_succeeded(m, 8)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]


@pytest.mark.sitl("px4", "ardupilot")
@pytest.mark.timeout(420)
def test_operator_abort_leaves_every_real_vehicle_holding(tmp_path: Path, sitl_swarms) -> None:
    swarm = _swarm(sitl_swarms)
    _land(swarm.ports)  # from the ground, whatever the test before left (ArduCopter takes off only there)
    rec = tmp_path / "rec"
    proc = start_fly(str(MISSION), "--connect", swarm.url, *READY, "--out", str(rec), "--quiet")
    try:
        wait_for_event(rec, "start", 240, proc)
        time.sleep(4.0 / SPEEDUP)  # moving at speed when the operator stops it
        proc.send_signal(signal.SIGINT)  # the operator's Ctrl-C: safe stop
        out, _ = proc.communicate(timeout=60)  # bounded: Hold acknowledged by all, record closed
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 1, out[-2000:]
    record = read_record(rec)
    kinds = [e["kind"] for e in record.events]
    assert "abort" in kinds and "hold" in kinds and "hold_failed" not in kinds
    assert not record.partial and record.metrics["aborted"] == "SIGINT"

    # Every vehicle holding: in Hold, armed, in the air, and within a bounded wait (PX4's stop has
    # a slow tail near 0.2 m/s for seconds) staying within 1 m of one spot for 5 s, on truth.
    obs = observe(swarm.ports, HOLD_WAIT_S + 5.0, ORIGIN, time_scale=SPEEDUP)
    for o in obs:
        t, mode, armed = o.heartbeats[-1]
        assert armed, f"udp {o.port} disarmed"
        if o.is_px4:
            assert mode == PX4_HOLD, f"udp {o.port}: PX4 mode {mode:#x}, not Hold"
        else:
            assert mode in ARDUPILOT_HOLD, f"udp {o.port}: ArduCopter mode {mode}, not BRAKE/LOITER"
        alt = o.truth_array()[:, 3].min()  # metres above the mission origin
        assert alt > 5.0, f"udp {o.port} at {alt:.1f} m"
        settled = o.holding_from(window_s=5.0, limit_m=1.0)
        print(f"[sitl] hold udp {o.port} ({'px4' if o.is_px4 else 'ardupilot'}): within 1 m for 5 s from "
              f"{settled} s after fly exited; drift over the first 5 s {o.drift_m(5.0):.2f} m")
        assert settled is not None and settled <= HOLD_WAIT_S, f"udp {o.port} still moving {HOLD_WAIT_S:g} s after"


@pytest.mark.sitl("px4", "ardupilot")
@pytest.mark.timeout(420)
def test_kill9_of_fly_leaves_real_vehicles_to_their_failsafes(tmp_path: Path, sitl_swarms) -> None:
    swarm = _swarm(sitl_swarms)
    _land(swarm.ports)
    rec = tmp_path / "rec"
    proc = start_fly(str(MISSION), "--connect", swarm.url, *READY, "--out", str(rec), "--quiet")
    try:
        wait_for_event(rec, "start", 240, proc)
        time.sleep(4.0 / SPEEDUP)
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        obs = observe(swarm.ports, 15.0, ORIGIN, time_scale=SPEEDUP)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        sitl_swarms.discard()  # failsafe landings: no flight can reuse this swarm
    for o in obs:
        if o.is_px4:  # offboard loss: PX4 leaves OFFBOARD on its own (COM_OF_LOSS_T)
            left = [m for _, m, armed in o.heartbeats if armed and px4_main_mode(m) != PX4_OFFBOARD_MAIN]
            assert left, f"udp {o.port}: PX4 still in OFFBOARD 15 s after fly died"
        else:  # GUID_TIMEOUT: ArduCopter stops the last velocity target and holds
            assert o.speed_ms() < 0.5, f"udp {o.port}: ArduCopter still moving at {o.speed_ms():.2f} m/s"
    record = read_record(rec)  # readable after kill -9: everything up to the kill
    assert record.partial and record.metrics is None
    assert len(record.samples) > 20 and record.truth is not None and len(record.truth) > 20
    assert "start" in [e["kind"] for e in record.events]
