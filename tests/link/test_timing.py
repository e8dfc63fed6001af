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


def test_a_vehicle_clock_that_runs_slow_is_reported_once_and_its_recovery_too() -> None:
    from dgf_mav.link.timing import ClockRate

    rate = ClockRate(window_s=5.0)
    verdicts = []
    vt = 0.0
    for k in range(1, 401):  # 40 mission s at 10 Hz; the vehicle's clock runs at 0.6 for the first 20
        vt += 0.1 * (0.6 if k <= 200 else 1.0)
        verdicts.append(rate.add(vt, k * 0.1))
    assert [v for v in verdicts if v] == ["slow", "ok"], [v for v in verdicts if v]
    assert verdicts.index("slow") < 120  # two windows of 5 s, not the whole run
    assert abs(rate.rate - 1.0) < 1e-6


def test_jitter_on_a_clock_that_keeps_up_is_never_called_slow() -> None:
    from dgf_mav.link.timing import ClockRate

    rng = np.random.default_rng(2)
    rate = ClockRate()
    for k in range(1, 3001):  # 300 s at 10 Hz, arrivals jittered by up to 80 ms
        assert rate.add(k * 0.1, k * 0.1 + rng.exponential(0.02)) is None


def _age_errors(rates, *, seed: int, min_delay: float = 0.002, jitter: float = 0.01, hz: float = 50.0,
                est: OffsetEstimator | None = None):
    """Feed samples from a vehicle whose clock runs at ``rates[k]`` of ours; yield the error of
    the sample time we reconstruct, in mission seconds, per sample."""
    rng = np.random.default_rng(seed)
    est = est if est is not None else OffsetEstimator()
    rtt = RttEstimator()
    rtt.add(2 * min_delay)
    vt, now = 5.0, 100.0
    for rate in rates:
        now += 1.0 / hz
        vt += rate / hz
        est.add(vt, now + min_delay + rng.exponential(jitter))
        yield sample_time(vt, est, rtt) - now


def test_a_vehicle_clock_running_slow_does_not_make_its_samples_look_old() -> None:
    # 75 % of our rate: a plain 10 s minimum read these samples up to 2.5 s old.
    est = OffsetEstimator()
    errors = np.array(list(_age_errors([0.75] * 1500, seed=3, est=est)))
    assert np.abs(errors[250:]).max() < 0.04, np.abs(errors[250:]).max()
    assert abs(est.slope - 0.25) < 0.01


def test_a_clock_that_starts_lagging_is_followed_within_seconds() -> None:
    errors = np.array(list(_age_errors([1.0] * 1000 + [0.7] * 1000 + [1.0] * 1000, seed=4)))
    assert np.abs(errors[100:1000]).max() < 0.01  # on time
    assert np.abs(errors[1000:1250]).max() < 0.7  # while the drift is being measured
    assert np.abs(errors[1250:2000]).max() < 0.04  # from 5 s into the lag
    assert np.abs(errors[2250:]).max() < 0.04  # and 5 s after it ends


def test_a_clock_that_keeps_up_shows_no_drift_under_heavy_jitter() -> None:
    est = OffsetEstimator()
    slopes = []
    for k, error in enumerate(_age_errors([1.0] * 3000, seed=5, jitter=0.04, est=est)):
        assert k < 100 or abs(error) < 0.02
        slopes.append(est.slope)
    assert max(map(abs, slopes)) < 0.003 + 1e-12


def test_a_small_drift_keeps_the_classic_window_the_profiles_were_identified_through() -> None:
    est = OffsetEstimator(window_s=10.0)
    diffs: list[tuple[float, float]] = []
    vt, now = 0.0, 50.0
    for _ in range(1500):  # 30 s at 50 Hz, the vehicle's clock at 98 % of ours
        now += 0.02
        vt += 0.98 * 0.02
        est.add(vt, now + 0.002)
        diffs.append((now, now + 0.002 - vt))
    assert est.slope == 0.0
    recent = [d for t, d in diffs if t >= now - 10.0]
    assert min(recent) <= est.offset <= min(d for t, d in diffs if t >= now - 5.0)
