"""The end-of-run rule shared by sim and fly: settle after the last crossing, then wait (bounded)
for the swarm to reach its target regions."""
import numpy as np

from dgf_mav.analysis.settle import SettleRule

ALL = np.ones(3, dtype=bool)


def run_until_end(rule: SettleRule, gathered_at: float | None, through_at: float = 5.0) -> tuple[float, str]:
    for k in range(2000):
        t = k * 0.05
        through = ALL if t >= through_at else np.array([True, True, False])
        gathered = ALL if gathered_at is not None and t >= gathered_at else np.array([True, False, True])
        why = rule.update(t, through, gathered=lambda g=gathered: g)
        if why is not None:
            return round(t, 2), why
    raise AssertionError("never ended")


def test_a_gathered_swarm_ends_settle_s_after_the_last_crossing():
    assert run_until_end(SettleRule(10.0, gather_s=20.0), gathered_at=0.0) == (15.0, "all through")


def test_stragglers_outside_the_target_region_are_waited_for():
    assert run_until_end(SettleRule(10.0, gather_s=20.0), gathered_at=22.0) == (22.0, "all through")


def test_the_wait_for_stragglers_is_bounded():
    assert run_until_end(SettleRule(10.0, gather_s=20.0), gathered_at=None) == (35.0, "all through")


def test_without_a_gathering_test_the_rule_is_the_plain_settle_time():
    rule = SettleRule(10.0)
    for k in range(1000):
        t = k * 0.05
        if rule.update(t, ALL) is not None:
            break
    assert round(t, 2) == 10.0
