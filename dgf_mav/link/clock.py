"""Mission time: the monotonic clock, optionally sped up (``--time-scale K``).

Everything the flight reasons about (telemetry age, prediction horizons, control periods,
heartbeat rates) is in mission seconds, because the vehicles' physics runs in mission time:
with K = 4 the mock flies four times faster and so must we. Only network waits (command
acks) are in wall seconds.
"""
from __future__ import annotations

import asyncio
import time


class ScaledClock:
    def __init__(self, scale: float = 1.0) -> None:
        if not scale > 0:
            raise ValueError("time scale must be positive")
        self.scale = scale
        self._t0 = time.monotonic()

    def now(self) -> float:
        """Mission seconds since this clock was made."""
        return (time.monotonic() - self._t0) * self.scale

    def wall_of(self, t: float) -> float:
        """The ``time.monotonic()`` instant at which mission time ``t`` arrives."""
        return self._t0 + t / self.scale

    async def sleep(self, seconds: float) -> None:
        await asyncio.sleep(max(0.0, seconds / self.scale))
