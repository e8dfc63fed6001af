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
    """Windowed minimum of ``arrival − vehicle_time`` (both in our mission seconds)."""

    def __init__(self, window_s: float = 10.0) -> None:
        self.half = window_s / 2.0
        self._cur = math.inf
        self._prev = math.inf
        self._bucket_start = -math.inf
        self._last_vehicle_t = -math.inf
        self.resets = 0
        self.samples = 0

    def add(self, vehicle_t: float, arrival_t: float) -> None:
        if vehicle_t < self._last_vehicle_t - 1.0:  # vehicle rebooted: its clock restarted
            self.reset()
            self.resets += 1
        self._last_vehicle_t = vehicle_t
        if arrival_t - self._bucket_start >= self.half:
            self._prev, self._cur = self._cur, math.inf
            self._bucket_start = arrival_t
        diff = arrival_t - vehicle_t
        if diff < self._cur:
            self._cur = diff
        self.samples += 1

    def reset(self) -> None:
        self._cur = self._prev = math.inf
        self._bucket_start = -math.inf
        self._last_vehicle_t = -math.inf

    @property
    def offset(self) -> float:
        """``min(arrival − vehicle_time)``; ``inf`` before the first sample."""
        return min(self._cur, self._prev)

    @property
    def ready(self) -> bool:
        return self.samples > 0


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
