"""Suite-wide settings: Hypothesis profiles, and how the two xdist workers split the suite.

Hypothesis explores with a fixed seed (``derandomize``): property tests still cover hundreds
of generated cases, but a CI run never turns red on a case no earlier run could have seen.
Set ``HYPOTHESIS_PROFILE=explore`` to search with fresh randomness locally.
"""
import os
from pathlib import Path

import pytest
from hypothesis import settings

settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("explore", deadline=None, max_examples=2000)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


# ---- two workers, one of them for everything that runs against a clock -----------------------
# The README's test command runs two pytest-xdist workers (``-n 2 --dist loadgroup`` in
# pyproject.toml). Every test that flies in real time (mock flights, MAVLink sessions, the
# broker, the browser, real SITL) is one group, so one worker runs them one after another, in
# file order (the SITL tier shares one swarm across its tests), exactly as a serial run would.
# The other worker takes the CPU-bound rest (core, properties, simulations, reports) at the
# lowest CPU priority, so on two cores it only uses what the flights leave: two flights side by
# side on this machine lost vehicles to staleness at 3-4x time scale (measured), a niced
# simulation beside one flight did not.
_HERE = Path(__file__).parent
REALTIME_DIRS = {"flight", "ground", "hardening", "identify", "link", "mock", "mqtt", "sitl", "view"}
REALTIME = "realtime"


def _is_realtime(item: pytest.Item) -> bool:
    """A test in a real-time folder, unless its module says it is pure computation
    (``pytestmark = pytest.mark.cpu_bound``: it steps a model, no socket, no clock)."""
    parts = Path(str(item.fspath)).relative_to(_HERE).parts
    return len(parts) > 1 and parts[0] in REALTIME_DIRS and item.get_closest_marker("cpu_bound") is None


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    realtime, rest = [], []
    for item in items:
        (realtime if _is_realtime(item) else rest).append(item)
    for item in realtime:
        item.add_marker(pytest.mark.xdist_group(REALTIME))
    # The group first: the scheduler hands the first work unit out first, so the real-time group
    # starts at once on one worker and never waits behind (or runs beside) a niced worker's share.
    items[:] = realtime + rest


@pytest.fixture(autouse=True)
def _cpu_bound_tests_yield_the_cpu(request: pytest.FixtureRequest):
    """Run a CPU-bound test at nice 19 under xdist, and restore the priority after it (root may;
    otherwise the worker stays niced, which only ever slows the CPU-bound share)."""
    if not hasattr(request.config, "workerinput") or request.node.get_closest_marker("xdist_group"):
        yield
        return
    before = os.getpriority(os.PRIO_PROCESS, 0)
    os.setpriority(os.PRIO_PROCESS, 0, 19)
    try:
        yield
    finally:
        try:
            os.setpriority(os.PRIO_PROCESS, 0, before)
        except PermissionError:
            pass
