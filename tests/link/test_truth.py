"""Simulator truth: decoding the real SITL messages, the record's truth track, scoring on it."""
from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from dgf_mav.analysis.metrics import MetricsAccumulator
from dgf_mav.analysis.truth import TruthScorer
from dgf_mav.link.codec import MavCodec
from dgf_mav.link.frames import Geodetic, MissionFrame
from dgf_mav.link.truth import TRUTH_MESSAGES, TruthTable
from dgf_mav.mission import load_mission
from dgf_mav.record import read_record, read_truth
from dgf_mav.record.writer import RecordWriter

ORIGIN = Geodetic(47.397742, 8.545594, 488.0)
MISSION = "missions/two_holes.yaml"


def _wire(msg: mavlink.MAVLink_message) -> mavlink.MAVLink_message:
    """Through real MAVLink bytes and our decoder, as a session receives it."""
    tx = MavCodec(sysid=1, compid=1)
    rx = MavCodec(sysid=255, compid=190, wanted=TRUTH_MESSAGES)
    (decoded,) = list(rx.decode(tx.encode(msg)))
    return decoded


def _hil_state(north: float, east: float, vn: float = 0.0, ve: float = 0.0) -> mavlink.MAVLink_message:
    geo = MissionFrame(ORIGIN).geodetic_of(np.array([north, east, -10.0]))
    return mavlink.MAVLink_hil_state_quaternion_message(
        0, [1, 0, 0, 0], 0, 0, 0, round(geo.lat * 1e7), round(geo.lon * 1e7), round(geo.alt * 1e3),
        round(vn * 100), round(ve * 100), 0, 0, 0, 0, 0, 0)


def _sim_state(north: float, east: float, vn: float = 0.0, ve: float = 0.0) -> mavlink.MAVLink_message:
    geo = MissionFrame(ORIGIN).geodetic_of(np.array([north, east, -10.0]))
    return mavlink.MAVLink_sim_state_message(
        1, 0, 0, 0, 0, 0, 0, 0, 0, -9.8, 0, 0, 0, geo.lat, geo.lon, geo.alt, 0, 0, vn, ve, 0,
        round(geo.lat * 1e7), round(geo.lon * 1e7))


@pytest.mark.parametrize("make", [_hil_state, _sim_state], ids=["px4_hil_state_quaternion", "ardupilot_sim_state"])
def test_truth_lands_in_the_mission_frame(make) -> None:
    table = TruthTable(2, MissionFrame(ORIGIN))
    assert table.on_message(1, _wire(make(12.5, -7.25, 3.0, -1.5)), now=4.0)
    assert not table.available  # vehicle 0 has not spoken yet
    np.testing.assert_allclose(table.ned[1, :2], [12.5, -7.25], atol=0.02)  # 1e-7 deg is ~1 cm
    np.testing.assert_allclose(table.vel[1, :2], [3.0, -1.5], atol=0.01)
    assert table.ned[1, 2] == pytest.approx(-10.0, abs=0.01)
    assert table.on_message(0, _wire(make(0.0, 0.0)), now=4.0)
    assert table.available


def test_unsimulated_zeros_and_garbage_are_refused() -> None:
    table = TruthTable(1, MissionFrame(ORIGIN))
    zeros = mavlink.MAVLink_hil_state_quaternion_message(0, [1, 0, 0, 0], 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)
    assert not table.on_message(0, _wire(zeros), now=0.0)
    nan = _sim_state(0.0, 0.0)
    nan.vn = math.nan
    assert not table.on_message(0, nan, now=0.0)
    assert table.samples[0] == 0


def test_max_speed_from_velocities_and_from_positions() -> None:
    mission = load_mission(MISSION)
    given = MetricsAccumulator(mission, 2)
    derived = MetricsAccumulator(mission, 2)
    for k in range(5):
        t = k * 0.1
        q = np.array([[-40.0 + 0.3 * k, 0.0], [-40.0, 20.0]])  # 3 m/s north
        given.update(t, q, p=np.array([[3.0, 0.0], [0.0, 4.0]]))
        derived.update(t, q)
    assert given.result()["max_speed_ms"] == pytest.approx(4.0)
    assert derived.result()["max_speed_ms"] == pytest.approx(3.0)


def test_scored_on_truth_when_the_estimates_hide_a_collision(tmp_path) -> None:
    """The estimates keep two vehicles 6 m apart; in truth they touch: the flight failed."""
    mission = load_mission(MISSION)
    frame = MissionFrame(ORIGIN)
    table = TruthTable(2, frame)
    record = RecordWriter(tmp_path, mission, 2)
    scorer = TruthScorer(mission, 2, table, tmp_path)
    estimate = MetricsAccumulator(mission, 2)
    for k in range(300):  # 15 s at 20 Hz, past the metrics' warm-up
        t = k * 0.05
        table.on_message(0, _wire(_hil_state(-30.0, 0.0)), now=t)
        table.on_message(1, _wire(_sim_state(-30.0, 1.0)), now=t)  # 1 m apart, width 2 m
        q_est = np.array([[-30.0, -3.0], [-30.0, 3.0]])
        estimate.update(t, q_est)
        record.append(t, q_est, np.zeros((2, 2)), 10.0, np.zeros(2), np.full(2, -1), np.zeros(2, bool),
                      np.zeros(2), np.zeros(2), np.zeros(2))
        scorer.update(t, now=t)
    result = scorer.apply(estimate.result())
    scorer.close()
    record.close(result)
    assert result["collisions"] == 0 and result["min_pair_distance_m"] == pytest.approx(6.0)
    assert result["truth"]["collisions"] == 1
    assert result["truth"]["min_pair_distance_m"] == pytest.approx(1.0, abs=0.03)
    assert result["judged_on"] == "truth" and result["success"] is False
    rec = read_record(tmp_path)
    assert rec.truth is not None and len(rec.truth) == 300
    np.testing.assert_allclose(rec.truth["q"][-1], [[-30.0, 0.0], [-30.0, 1.0]], atol=0.03)
    np.testing.assert_array_equal(rec.truth["t"], rec.samples["t"])


def test_a_flight_without_truth_is_judged_on_estimates(tmp_path) -> None:
    mission = load_mission(MISSION)
    scorer = TruthScorer(mission, 2, TruthTable(2, MissionFrame(ORIGIN)), tmp_path)
    estimate = MetricsAccumulator(mission, 2)
    for k in range(10):
        estimate.update(k * 0.05, np.array([[-30.0, -3.0], [-30.0, 3.0]]))
        scorer.update(k * 0.05, now=k * 0.05)
    result = scorer.apply(estimate.result())
    assert result["truth"] is None and result["judged_on"] == "estimate"
    assert read_truth(tmp_path, 2) is None  # no truth.bin for a mock or real flight
