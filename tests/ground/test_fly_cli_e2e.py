"""The paper missions flown by ``dgf-mav fly`` over real UDP against the mock (a child process).

Figures these runs produced on the development machine (2 cores, time scale 4) are in the
issue note; here only outcomes are asserted.
"""
import pytest
from pymavlink import mavutil

from .conftest import MISSIONS, SCALE, dgf_mav, metrics

pytestmark = pytest.mark.slow


def _safe(m: dict) -> None:
    assert m["collisions"] == 0
    assert m["wall_crashes"] == 0
    assert m["max_hole_occupancy"] <= 1


def test_n8_embedded_default_succeeds_and_writes_the_record(tmp_path) -> None:
    out = tmp_path / "run"
    res = dgf_mav("fly", str(MISSIONS / "two_holes.yaml"), "--time-scale", str(SCALE), "--out", str(out))
    assert res.returncode == 0, res.stdout + res.stderr
    m = metrics(out)
    assert m["success"] and m["passed"] == 8
    _safe(m)
    loop = m["loop"]
    assert loop["cycles"] > 0 and {"rate_hz", "overruns", "p50_ms", "p99_ms", "telemetry_age_ms_p50"} <= set(loop)
    for name in ("samples.bin", "events.jsonl", "mission.yaml", "flight.tlog"):
        assert (out / name).stat().st_size > 0
    log = mavutil.mavlink_connection(str(out / "flight.tlog"))
    kinds = set()
    for _ in range(60000):
        msg = log.recv_match()
        if msg is None:
            break
        kinds.add(msg.get_type())
        if {"COMMAND_LONG", "COMMAND_ACK", "SET_POSITION_TARGET_LOCAL_NED"} <= kinds:
            break
    assert {"HEARTBEAT", "LOCAL_POSITION_NED", "COMMAND_LONG", "COMMAND_ACK", "SET_POSITION_TARGET_LOCAL_NED"} <= kinds
    assert "SUCCESS" in res.stdout


@pytest.mark.long  # CI budget (73 s at 1.5x): the claim runs deterministically in tests/test_sim_vehicles.py,
# and the lossy link over UDP in tests/hardening/test_link_faults.py
def test_n28_succeeds_with_loss_and_delay(tmp_path) -> None:
    out = tmp_path / "run"
    # Latency compensation on a vehicle the predictor models exactly (the 0.2 s loop and the
    # first-order predictor): this pins what prediction buys. On the identified PX4 response
    # with the model predictor the same flight succeeded once so far (README "Results"); one
    # run is not enough to make it the test.
    # Time scale 1.5, not SCALE: at 1x this flight costs 0.77 cores (fly 0.32, the mock 0.44,
    # measured), so 3x asked 2.3 cores of a 2-core host and failed there (3 collisions in CI;
    # 13 at 4x). At 1.5x it needs about 1.2.
    res = dgf_mav("fly", str(MISSIONS / "two_holes_n28.yaml"), "--time-scale", "1.5", "--mock-loss", "0.1",
                  "--mock-delay", "30", "--mock-profile", "ideal", "--predictor", "lag", "--out", str(out), "--quiet",
                  timeout=400)
    m = metrics(out)
    assert res.returncode == 0, (res.stderr, {k: m[k] for k in ("passed", "collisions", "wall_crashes")})
    assert m["success"] and m["passed"] == 28
    _safe(m)
    assert m["loop"]["telemetry_age_ms_p50"] > 30  # the condition really was this stale


@pytest.mark.long  # the same claim runs deterministically in tests/test_sim_vehicles.py in seconds
def test_n28_fails_without_prediction_at_30ms(tmp_path) -> None:
    out = tmp_path / "run"
    res = dgf_mav("fly", str(MISSIONS / "two_holes_n28.yaml"), "--time-scale", str(SCALE), "--mock-delay", "30",
                  "--mock-profile", "ideal", "--no-predict", "--out", str(out), "--quiet", timeout=400)
    m = metrics(out)
    assert res.returncode == 1
    assert not m["success"]
    assert m["predictor"]["model"] == "none"
    assert m["wall_crashes"] > 0 or m["collisions"] > 0 or m["passed"] < 28
