import numpy as np

from dgf_mav.link.timing import OffsetEstimator, RttEstimator, sample_time


def test_offset_is_robust_to_jitter_and_age_is_recovered() -> None:
    rng = np.random.default_rng(1)
    true_offset, min_delay = 123.4, 0.03
    est, rtt = OffsetEstimator(window_s=10.0), RttEstimator()
    for k in range(200):
        vt = k * 0.02
        delay = min_delay + rng.exponential(0.02)  # heavy-tailed network jitter
        est.add(vt, vt + true_offset + delay)
    rtt.add(2 * min_delay + 0.004)
    rtt.add(2 * min_delay)  # best round trip wins
    assert abs(est.offset - (true_offset + min_delay)) < 0.005
    assert abs(rtt.one_way - min_delay) < 1e-9
    # A sample stamped vt was taken at vt + true_offset on our clock.
    assert abs(sample_time(1.0, est, rtt) - (1.0 + true_offset)) < 0.005


def test_reboot_resets_the_offset() -> None:
    est = OffsetEstimator()
    est.add(100.0, 200.0)
    est.add(0.5, 201.0)  # vehicle time restarted
    assert est.resets == 1
    assert abs(est.offset - 200.5) < 1e-9


def test_window_forgets_old_minimum() -> None:
    est = OffsetEstimator(window_s=2.0)
    est.add(0.0, 10.0)  # offset 10
    for k in range(1, 60):
        est.add(k * 0.1, 10.5 + k * 0.1)  # clock stepped by 0.5 s
    assert abs(est.offset - 10.5) < 1e-9
