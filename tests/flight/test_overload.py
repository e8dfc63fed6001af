"""A ground loop that cannot keep its control rate says so: unit rules of the window, and a
flight on the mock whose controller is too slow for the period for a while (a user's expensive
controller, or a machine short of CPU) logs one ``overload`` warning with the ratio and a hint,
and goes on to finish once the loop keeps up again."""
from __future__ import annotations

import time

import pytest

from dgf_mav.flight.flight import make_controller
from dgf_mav.flight.overload import OverloadWatch

from .harness import fly, read_events, until


def _watch(window: int = 10) -> tuple[OverloadWatch, list[float]]:
    tripped: list[float] = []
    return OverloadWatch(window, tripped.append), tripped


def test_scattered_slow_cycles_are_not_an_overload() -> None:
    watch, tripped = _watch()
    for k in range(1000):
        watch.period(k % 3 == 0)  # a third of the periods late, for ever
    assert tripped == [] and 0.3 <= watch.worst_ratio <= 0.5


def test_most_of_the_window_late_trips_once() -> None:
    watch, tripped = _watch()
    for _ in range(50):
        watch.period(False)
    for _ in range(30):
        watch.period(True)
    assert len(tripped) == 1 and tripped[0] > 0.5


def test_lost_periods_count_and_outside_the_streaming_phases_nothing_is_judged() -> None:
    watch, tripped = _watch()
    for _ in range(20):
        watch.period(True, skipped=5, judged=False)  # e.g. waiting for vehicles: nobody depends on it
    assert tripped == []
    watch.period(False, skipped=9)  # nine periods lost before an on-time cycle
    assert tripped == [0.9]


class _SlowDown:
    """DGF whose every step takes ``delay`` wall seconds once ``slow`` is set."""

    def __init__(self, mission, n: int) -> None:
        self.inner = make_controller(mission, algo="dgf", n=n)
        self.slow = False
        self.delay = 0.03

    def step(self, *args, **kwargs):
        if self.slow:
            time.sleep(self.delay)  # 2.4 periods at --time-scale 4
        return self.inner.step(*args, **kwargs)

    def __getattr__(self, name: str):
        return getattr(self.inner, name)


@pytest.mark.slow
@pytest.mark.timeout(240)
async def test_a_loop_that_falls_behind_for_a_while_is_reported_once_and_the_flight_goes_on(tmp_path) -> None:
    made: list[_SlowDown] = []

    def factory(mission, n):
        made.append(_SlowDown(mission, n))
        return made[-1]

    async def during(flight, rec, swarm) -> None:
        made[0].slow = True  # 2.4 periods per step: every period overruns
        flight.fault_at = time.monotonic()
        await until(lambda: "overload" in rec.kinds(), 30.0, "the overload warning")
        made[0].slow = False

    flight, rec, error, result, took = await fly(tmp_path, n=3, controller=factory, during=during, timeout=200)
    assert error is None, error
    events = read_events(flight.out_dir)
    overload = [e for e in events if e["kind"] == "overload"]
    assert len(overload) == 1 and overload[0]["overrun_ratio"] > 0.6 and overload[0]["phase"] == "dgf", overload
    assert "lower --time-scale" in overload[0]["hint"]
    assert result["aborted"] is None and result["passed"] == 3 and result["collisions"] == 0, (
        result["aborted"], result["passed"], result["collisions"])
