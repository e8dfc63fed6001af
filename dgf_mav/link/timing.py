"""How old is a telemetry sample? Vehicle timestamps mapped onto our clock.

Arrival time is not sample time: the network and the OS add a variable delay. The vehicle
stamps every sample (``time_boot_ms``), so ``arrival − vehicle_time = offset + delay`` with
delay ≥ the path's minimum. The minimum of that difference over recent samples is the offset
plus the minimum one-way delay, and it is robust to jitter (late datagrams only raise the
difference). The minimum one-way delay itself is half the best round trip we measure (TIMESYNC
or command acks). So the sample was taken at ``vehicle_time + min_diff − one_way`` on our
clock, and its age is ``now`` minus that.

Vehicle clocks drift against ours and vehicles reboot, so the minimum is taken over a sliding
window (two half-windows, O(1) per sample) and reset when vehicle time jumps backwards.
"""
from __future__ import annotations

import math


class OffsetEstimator:
    """Lower envelope of ``arrival − vehicle_time`` (both in our mission seconds), drift included.

    The minimum over a window is robust to jitter, but only while the two clocks run at the same
    rate. A vehicle whose clock runs slow (a SITL or mock that cannot keep up with its speed-up,
    a starved machine) makes the difference grow steadily, and the minimum then lags the truth
    by up to the window times the shortfall: at 75 % rate a 10 s window read the ages 1-2 s too
    old and the predictor flew every vehicle that far into a future that never came (the mock at
    ``--time-scale 4`` with N=28 did exactly that).

    So the drift is measured: the Theil-Sen slope through the minima of the last ``SLOPE_BUCKETS``
    half-second buckets (a median of pairwise slopes: one bucket whose every sample was late does
    not tilt it). Beyond ``DRIFT`` (5 %) the offset is the newest buckets' minimum carried along
    that slope: within 25 ms at 75 % rate, 0.3 s for a second or two while the rate changes.
    Below it, the classic windowed minimum (two halves of the window, as before), because the
    shipped response profiles were identified through it: PX4 SIH's clock runs 1-3 % slow on a
    loaded host, the windowed minimum reads its samples some tens of ms old, and the fitted dead
    time is short by as much, so the two cancel. Measured ages for those vehicles made real PX4
    fly 42.2-45.2 s against 41.0 s, and a refit on them (dead time 0.104 s instead of 0.024 s)
    wants the predictor retuned first (it flew `sim --vehicle` 45.9 s against 39.9 s). When a
    drift ends, the window starts afresh, so the minima of the drifting spell do not linger.
    """

    SLOPE_BUCKETS = 8  # half-second buckets: 4 s of drift measurement
    BUCKET_S = 0.5
    DRIFT = 0.05
    MAX_SLOPE = 0.9  # a clock at a tenth of ours or slower is not tracked any further

    def __init__(self, window_s: float = 10.0) -> None:
        self.half = window_s / 2.0
        self._done: list[tuple[float, float]] = []  # (arrival of the minimum, minimum) per bucket
        self._cur = math.inf
        self._cur_t = 0.0
        self._bucket_start = -math.inf
        self._win_cur = self._win_prev = math.inf  # the classic window's two halves
        self._half_start = -math.inf
        self._last_vehicle_t = -math.inf
        self._last_arrival = 0.0
        self.slope = 0.0  # d(offset)/dt while drifting (positive: the vehicle's clock runs slow)
        self.resets = 0
        self.samples = 0

    def add(self, vehicle_t: float, arrival_t: float) -> None:
        if vehicle_t < self._last_vehicle_t - 1.0:  # vehicle rebooted: its clock restarted
            self.reset()
            self.resets += 1
        self._last_vehicle_t = vehicle_t
        if arrival_t - self._bucket_start >= self.BUCKET_S:
            self._close_bucket()
            self._bucket_start = arrival_t
        if arrival_t - self._half_start >= self.half:
            self._win_prev, self._win_cur = self._win_cur, math.inf
            self._half_start = arrival_t
        diff = arrival_t - vehicle_t
        if diff < self._cur:
            self._cur, self._cur_t = diff, arrival_t
        if diff < self._win_cur:
            self._win_cur = diff
        self._last_arrival = arrival_t
        self.samples += 1

    def _close_bucket(self) -> None:
        if math.isfinite(self._cur):
            self._done.append((self._cur_t, self._cur))
            del self._done[: -self.SLOPE_BUCKETS]
        self._cur = math.inf
        slope = _theil_sen(self._done) if len(self._done) >= 4 else 0.0
        drifting = abs(slope) >= self.DRIFT
        if self.slope != 0.0 and not drifting:  # the drift ended: its minima must not linger
            self._win_cur = self._win_prev = math.inf
            self._half_start = self._last_arrival
        self.slope = max(-self.MAX_SLOPE, min(self.MAX_SLOPE, slope)) if drifting else 0.0

    def reset(self) -> None:
        self._done = []
        self._cur = math.inf
        self._bucket_start = -math.inf
        self._win_cur = self._win_prev = math.inf
        self._half_start = -math.inf
        self._last_vehicle_t = -math.inf
        self.slope = 0.0

    @property
    def offset(self) -> float:
        """The envelope at the latest arrival; ``inf`` before the first sample."""
        if self.slope == 0.0:
            return min(self._win_cur, self._win_prev)
        # The newest bucket minima (the closed one and the open one), carried to the latest arrival.
        newest = [(self._cur_t, self._cur)] + self._done[-1:]
        return min(m + self.slope * (self._last_arrival - t) for t, m in newest)

    @property
    def ready(self) -> bool:
        return self.samples > 0


def _theil_sen(points: list[tuple[float, float]]) -> float:
    slopes = sorted((m2 - m1) / (t2 - t1) for k, (t1, m1) in enumerate(points) for t2, m2 in points[k + 1:]
                    if t2 - t1 > 1e-9)
    if not slopes:
        return 0.0
    mid = len(slopes) // 2
    return slopes[mid] if len(slopes) % 2 else 0.5 * (slopes[mid - 1] + slopes[mid])


class RttEstimator:
    """Best round trip seen recently, in mission seconds; its half is the one-way delay."""

    def __init__(self, default_one_way: float = 0.0, window: int = 32) -> None:
        self.default_one_way = default_one_way
        self.window = window
        self._samples: list[float] = []
        self.last = math.nan

    def add(self, rtt: float) -> None:
        if rtt < 0 or not math.isfinite(rtt):
            return
        self.last = rtt
        self._samples.append(rtt)
        if len(self._samples) > self.window:
            del self._samples[0]

    @property
    def one_way(self) -> float:
        return min(self._samples) / 2.0 if self._samples else self.default_one_way

    @property
    def measured(self) -> bool:
        return bool(self._samples)


def sample_time(vehicle_t: float, offsets: OffsetEstimator, rtt: RttEstimator) -> float:
    """When, on our clock, a sample stamped ``vehicle_t`` by the vehicle was taken."""
    return vehicle_t + offsets.offset - rtt.one_way


class ClockRate:
    """Vehicle seconds per mission second, measured over windows; says when a vehicle's clock
    falls behind ours and when it is back.

    Why: a SITL that cannot keep up with ``--speedup`` (too many instances for the cores) runs
    its whole world slower than the mission clock that ``fly --time-scale`` assumes. Nothing
    fails outright: the offsets absorb it, telemetry looks merely old, the vehicles respond
    "slowly", and the controller, timing everything in mission seconds, falls behind its own
    schedule (a mixed swarm at 2x collided in CI that way). Two windows in a row below
    ``slow`` report it; a window back above ``ok`` clears it."""

    def __init__(self, window_s: float = 5.0, *, slow: float = 0.85, ok: float = 0.95) -> None:
        self.window_s = window_s
        self.slow, self.ok = slow, ok
        self.rate = math.nan
        self.lagging = False
        self._anchor: tuple[float, float] | None = None
        self._slow_windows = 0

    def add(self, vehicle_t: float, arrival_t: float) -> str | None:
        """``"slow"`` or ``"ok"`` when the verdict changes, else None."""
        if self._anchor is None:
            self._anchor = (vehicle_t, arrival_t)
            return None
        v0, a0 = self._anchor
        if arrival_t - a0 < self.window_s:
            return None
        self.rate = (vehicle_t - v0) / (arrival_t - a0)
        self._anchor = (vehicle_t, arrival_t)
        self._slow_windows = self._slow_windows + 1 if self.rate < self.slow else 0
        if not self.lagging and self._slow_windows >= 2:
            self.lagging = True
            return "slow"
        if self.lagging and self.rate >= self.ok:
            self.lagging = False
            return "ok"
        return None

    def reset(self) -> None:
        """The vehicle's clock restarted or jumped: measure afresh."""
        self._anchor = None
        self._slow_windows = 0
