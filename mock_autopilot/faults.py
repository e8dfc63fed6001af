"""Network fault injection: loss, delay, jitter (which reorders) and duplication, per datagram.

Kept apart from the swarm so the same lossy channel can wrap both directions and be tested on
its own. Delays are wall-clock: they model the network, not the simulated vehicle.
"""
from __future__ import annotations

import random
from collections import Counter
from dataclasses import dataclass, field


@dataclass
class FaultInjector:
    loss: float = 0.0  # probability of dropping each datagram
    delay_ms: float = 0.0
    jitter_ms: float = 0.0  # uniform +- jitter around delay; > 0 can reorder datagrams
    duplicate: float = 0.0  # probability of sending a datagram twice (the copy gets its own delay)
    seed: int | None = None
    counters: Counter[str] = field(default_factory=Counter)

    def __post_init__(self) -> None:
        if not 0.0 <= self.loss <= 1.0:
            raise ValueError(f"loss must be a probability in [0, 1], got {self.loss}")
        if not 0.0 <= self.duplicate <= 1.0:
            raise ValueError(f"duplicate must be a probability in [0, 1], got {self.duplicate}")
        if self.delay_ms < 0 or self.jitter_ms < 0:
            raise ValueError("delay and jitter must not be negative")
        self._rng = random.Random(self.seed)

    @property
    def active(self) -> bool:
        return self.loss > 0 or self.delay_ms > 0 or self.jitter_ms > 0 or self.duplicate > 0

    def plans(self) -> list[float]:
        """Delays for each copy of this datagram to send: [] dropped, two entries duplicated."""
        first = self.plan()
        if first is None:
            return []
        if self.duplicate and self._rng.random() < self.duplicate:
            self.counters["duplicated"] += 1
            second = self._delay()
            return [first, second]
        return [first]

    def plan(self) -> float | None:
        """Seconds to hold this datagram back, or ``None`` to drop it."""
        if self.loss and self._rng.random() < self.loss:
            self.counters["dropped"] += 1
            return None
        delay = self._delay()
        if delay > 0:
            self.counters["delayed"] += 1
        return delay

    def _delay(self) -> float:
        delay = self.delay_ms
        if self.jitter_ms:
            delay += self._rng.uniform(-self.jitter_ms, self.jitter_ms)
        return max(0.0, delay) / 1000.0
