"""The separation barrier: closing speed capped by what the slower UAV can brake, passers not pushed
(or barely, once clear of their opening), repeated until a crowd settles."""
import numpy as np
import pytest

from dgf_mav.core.params import MotionState
from dgf_mav.core.separation import (PASSER_YIELD, Braking, closing_speed_limit, limit_closing, stopping_points,
                                     yield_shares)
from dgf_mav.core.vectors import within_limit

DT = 0.05
FLOOR = 4.45


def closing_after(q: np.ndarray, p: np.ndarray, u: np.ndarray) -> float:
    v = p + u * DT
    e = (q[0] - q[1]) / np.linalg.norm(q[0] - q[1])
    return float(-(v[0] - v[1]) @ e)


def test_the_limit_is_the_speed_that_stops_within_the_gap():
    lag, decel = np.array([0.8]), np.array([1.4])
    v = closing_speed_limit(np.array([2.0]), lag, decel)[0]
    assert v * 0.8 + v * v / (2 * 1.4) == pytest.approx(2.0)
    assert closing_speed_limit(np.array([-1.0]), lag, decel)[0] == 0.0


def test_a_head_on_pair_is_slowed_to_the_limit_and_sideways_motion_is_kept():
    q = np.array([[0.0, 0.0], [6.0, 0.0]])
    p = np.array([[2.0, 1.0], [-2.0, 0.0]])  # closing at 4 m/s, UAV 0 also drifting east... north 1 m/s
    u = np.zeros((2, 2))
    braking = Braking.uniform(2, lag=0.8, decel=1.4)
    out, capped = limit_closing(q, p, u, DT, FLOOR, braking, np.ones(2, bool), reach=30.0)
    limit = closing_speed_limit(np.array([6.0 - FLOOR]), braking.lag[:1], braking.decel[:1])[0]
    assert capped == 1
    assert closing_after(q, p, out) == pytest.approx(limit)
    assert (p + out * DT)[0, 1] == pytest.approx(1.0)  # across the pair's axis: untouched
    assert out[0, 0] == pytest.approx(-out[1, 0])  # shared half and half


def test_the_slower_vehicle_sets_the_limit():
    q = np.array([[0.0, 0.0], [7.0, 0.0]])
    p = np.array([[1.5, 0.0], [-1.5, 0.0]])
    quick = Braking(lag=np.array([0.05, 0.05]), decel=np.array([4.0, 4.0]))
    mixed = Braking(lag=np.array([0.05, 0.8]), decel=np.array([4.0, 1.4]))
    active = np.ones(2, bool)
    _, capped_quick = limit_closing(q, p, np.zeros((2, 2)), DT, FLOOR, quick, active, reach=30.0)
    out, capped_mixed = limit_closing(q, p, np.zeros((2, 2)), DT, FLOOR, mixed, active, reach=30.0)
    assert capped_quick == 0 and capped_mixed == 1
    assert closing_after(q, p, out) < 3.0


def test_a_passer_is_not_pushed_its_partner_takes_the_whole_correction():
    q = np.array([[0.0, 0.0], [5.0, 1.0]])
    p = np.array([[2.0, 0.0], [0.0, 0.0]])
    braking = Braking.uniform(2, lag=0.8, decel=1.4)
    yields = np.array([False, True])  # UAV 0 is passing its hole
    out, capped = limit_closing(q, p, np.zeros((2, 2)), DT, FLOOR, braking, np.ones(2, bool), reach=30.0,
                                yields=yields)
    assert capped == 1
    assert np.all(out[0] == 0.0)
    assert out[1] @ (q[1] - q[0]) > 0  # the other one gets out of the way


def test_pairs_apart_slow_or_inactive_are_left_alone():
    q = np.array([[0.0, 0.0], [40.0, 0.0], [0.0, 5.0]])
    p = np.array([[3.0, 0.0], [-3.0, 0.0], [0.0, -3.0]])
    braking = Braking.uniform(3, lag=0.05, decel=4.0)
    active = np.array([True, True, False])  # the close one (2) is out of the game
    out, capped = limit_closing(q, p, np.zeros((3, 2)), DT, FLOOR, braking, active, reach=20.0)
    assert capped == 0 and np.all(out == 0.0)


def test_a_passer_driving_into_a_chain_is_answered_by_the_whole_chain():
    """One round of corrections held UAV 1 off the passer but pushed it into UAV 2, and so on
    down the chain (sim N=100: 3.94 m against the 4.45 m floor). The rounds repeat until no
    pair closes faster than it may."""
    q = np.array([[0.0, 0.0], [4.5, 0.0], [9.0, 0.0], [13.5, 0.0]])
    p = np.array([[1.5, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    braking = Braking.uniform(4, lag=DT, decel=4.0)
    yields = np.array([0.0, 1.0, 1.0, 1.0])  # UAV 0 is passing its hole
    active = np.ones(4, bool)

    def worst_excess(u: np.ndarray) -> float:
        v = p + u * DT
        worst = -np.inf
        for i in range(3):
            e = (q[i] - q[i + 1]) / np.linalg.norm(q[i] - q[i + 1])
            allowed = closing_speed_limit(np.array([4.5 - FLOOR]), braking.lag[:1], braking.decel[:1])[0]
            worst = max(worst, float(-(v[i] - v[i + 1]) @ e) - allowed)
        return worst

    once, _ = limit_closing(q, p, np.zeros((4, 2)), DT, FLOOR, braking, active, reach=20.0, yields=yields, passes=1)
    out, capped = limit_closing(q, p, np.zeros((4, 2)), DT, FLOOR, braking, active, reach=20.0, yields=yields)
    assert worst_excess(once) > 0.1  # one round leaves the middle of the chain closing too fast
    assert worst_excess(out) < 1e-6 and capped >= 1
    assert np.all(out[0] == 0.0)  # the passer itself is still not pushed


def test_a_safety_correction_is_kept_whole_within_the_acceleration_limit():
    correction = np.array([[-6.0, 0.0], [1.0, 0.0]])
    rest = np.array([[0.0, 8.0], [2.0, 0.0]])
    out = within_limit(correction, rest, 8.0)
    assert np.linalg.norm(out[0]) == pytest.approx(8.0)
    assert out[0, 0] == pytest.approx(-6.0)  # the correction whole, the flocking part cut
    assert out[1].tolist() == pytest.approx([3.0, 0.0])  # within the limit: untouched
    assert np.linalg.norm(within_limit(np.array([[-10.0, 0.0]]), np.zeros((1, 2)), 8.0)) == pytest.approx(8.0)


def test_a_passer_gives_way_a_little_only_once_clear_of_its_opening():
    state = np.array([MotionState.S3, MotionState.S3, MotionState.S3, MotionState.S4])
    pass_hole = np.array([0, 0, 0, -1])
    stage = np.array([0, 1, 1, 0])  # the first is before its wall, the others past it
    s = np.array([[-3.0], [0.5], [4.0], [-8.0]])  # distance past the wall
    shares = yield_shares(state, pass_hole, stage, np.array([0]), s, clear=2.5)
    assert shares.tolist() == [0.0, 0.0, PASSER_YIELD, 1.0]
    assert 0.0 < PASSER_YIELD < 0.5


def test_a_paused_uav_holds_where_it_comes_to_rest_not_where_it_was():
    q = np.array([[0.0, 0.0], [10.0, 0.0]])
    v = np.array([[2.0, 0.0], [0.0, 0.0]])
    braking = Braking(lag=np.array([0.5, 0.5]), decel=np.array([1.0, 1.0]))
    stop = stopping_points(q, v, braking)
    assert stop[0].tolist() == pytest.approx([2.0 * 0.5 + 4.0 / 2.0, 0.0])  # lag at speed, then braking
    assert stop[1].tolist() == [10.0, 0.0]  # at rest: where it is
    assert stopping_points(q, v, None).tolist() == q.tolist()  # no braking figures: where it was
