"""The stall rule on its own: gaps are measured from cycle start to cycle start, so a process
suspended in the middle of a cycle is a stall (not a swarm of vehicles judged stale)."""
from __future__ import annotations

import time

from dgf_mav.flight.stall import StallWatch


def _watch(limit_s: float, streaming: bool = True) -> tuple[StallWatch, list[float]]:
    gaps: list[float] = []
    return StallWatch(limit_s, gaps.append, streaming=lambda: streaming), gaps


def test_suspension_inside_a_cycle_is_a_stall_at_the_next_cycle() -> None:
    watch, gaps = _watch(0.1)
    watch.reset()
    watch.check()  # a cycle starts on time...
    time.sleep(0.25)  # ...and the process is held before it ends
    watch.check()  # the next cycle starts right after the cycle that was held
    assert watch.stalled and len(gaps) == 1 and gaps[0] >= 0.25


def test_on_time_cycles_are_no_stall_and_one_stall_is_reported_once() -> None:
    watch, gaps = _watch(0.1)
    watch.reset()
    for _ in range(5):
        watch.check()
        time.sleep(0.01)
    assert not watch.stalled and gaps == []
    time.sleep(0.15)
    watch.check()
    time.sleep(0.15)
    watch.check()
    assert watch.stalled and len(gaps) == 1


def test_no_stall_while_nothing_is_streamed() -> None:
    watch, gaps = _watch(0.05, streaming=False)
    watch.reset()
    time.sleep(0.1)
    watch.check()
    assert not watch.stalled and gaps == []
