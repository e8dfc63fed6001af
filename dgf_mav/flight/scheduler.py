"""Absolute-deadline periodic scheduling and the loop's own health figures.

Why not ``sleep(dt)`` after each cycle: the cycle's own run time and every scheduling delay
would add up and the control rate would sag under load, which is exactly when it matters.
Deadlines are ``t0 + k·period``; a late wake-up runs at once, and if whole periods were lost
they are skipped (counted as overruns) rather than run back to back on stale data.

Because of that re-basing, ``late`` only ever measures a cycle's own delay within one period:
it cannot tell a suspended process from a busy one. Whether the loop stalled is measured
elsewhere, as the wall time between cycles (:mod:`dgf_mav.flight.stall`).
"""
from __future__ import annotations

import asyncio
import math
import time

import numpy as np

__all__ = ["LoopStats", "Ticker"]


class LoopStats:
    """Cycle times, lateness and overruns in wall milliseconds; telemetry age in mission ms."""

    def __init__(self, period_wall: float, scale: float, keep: int = 200_000) -> None:
        self.period_wall = period_wall
        self.scale = scale
        self.cycles = 0
        self.overruns = 0
        self.skipped = 0
        self.stalls = 0
        self._cycle_ms: list[float] = []
        self._late_ms: list[float] = []
        self._ages: list[np.ndarray] = []
        self._ages_kept = 0
        self._keep = keep
        self.started = time.monotonic()

    def cycle(self, late_s: float, run_s: float) -> None:
        self.cycles += 1
        self._cycle_ms.append(run_s * 1e3)
        self._late_ms.append(late_s * 1e3)
        if late_s + run_s > self.period_wall:
            self.overruns += 1

    def ages(self, ages_s: np.ndarray) -> None:
        if self._ages_kept < self._keep and ages_s.size:
            a = ages_s[np.isfinite(ages_s)] * 1e3
            self._ages.append(a.astype(np.float32))
            self._ages_kept += a.size

    def recent(self, cycles: int = 200) -> dict[str, float | None]:
        """Live figures for the status line: p99 of the last cycles, median age of the last sample."""
        tail = self._cycle_ms[-cycles:]
        ages = self._ages[-1] if self._ages else np.empty(0)
        return {"p99_ms": float(np.percentile(tail, 99)) if tail else None,
                "age_ms": float(np.median(ages)) if ages.size else None}

    def summary(self) -> dict[str, float | int | None]:
        elapsed = max(time.monotonic() - self.started, 1e-9)

        def pct(values: list[float] | np.ndarray, q: float) -> float | None:
            return round(float(np.percentile(values, q)), 3) if len(values) else None

        ages = np.concatenate(self._ages) if self._ages else np.empty(0)
        return {
            "rate_hz": round(self.cycles / elapsed / self.scale, 3),
            "wall_rate_hz": round(self.cycles / elapsed, 3),
            "period_ms": round(self.period_wall * 1e3, 3),
            "cycles": self.cycles,
            "overruns": self.overruns,
            "overrun_ratio": round(self.overruns / self.cycles, 5) if self.cycles else None,
            "skipped_periods": self.skipped,
            "stalls": self.stalls,
            "p50_ms": pct(self._cycle_ms, 50),
            "p99_ms": pct(self._cycle_ms, 99),
            "max_ms": round(max(self._cycle_ms), 3) if self._cycle_ms else None,
            "late_p99_ms": pct(self._late_ms, 99),
            "telemetry_age_ms_p50": pct(ages, 50),
            "telemetry_age_ms_p99": pct(ages, 99),
        }


class Ticker:
    """``async for late in Ticker(period)`` yields once per period, at absolute deadlines."""

    def __init__(self, period_wall: float, stats: LoopStats | None = None) -> None:
        self.period = period_wall
        self.stats = stats
        self._t0 = time.monotonic()
        self._k = 0
        self.deadline = self._t0

    def __aiter__(self) -> "Ticker":
        return self

    async def __anext__(self) -> float:
        self.deadline = self._t0 + self._k * self.period
        delay = self.deadline - time.monotonic()
        if delay > 0:
            await asyncio.sleep(delay)
        else:
            await asyncio.sleep(0)  # let sockets and commands run even when behind
        late = time.monotonic() - self.deadline
        if late >= self.period:
            lost = int(math.floor(late / self.period))
            self._k += lost
            self.deadline += lost * self.period
            late -= lost * self.period
            if self.stats is not None:
                self.stats.skipped += lost
                self.stats.overruns += lost  # a lost period is an overrun too
        self._k += 1
        return late
