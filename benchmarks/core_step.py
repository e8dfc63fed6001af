"""Core cost per control step vs swarm size, memory at N=10000, and the full N=28 mission.

Run: ``python benchmarks/core_step.py``. Prints a table; targets (issue 2): N=1000 ≤ 2 ms per
step, growth 1000 → 4000 at most 6×, N=10000 under 500 MB, the 160 s N=28 paper mission in
under 1 s of wall time. Swarms are spawned as the paper does (disk of radius 2.5·√N, 2.5 m
spacing) in front of a wall with two holes, and stepped through the decision so the games run.
"""
from __future__ import annotations

import argparse
import resource
import statistics
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dgf_mav.mission import load_mission  # noqa: E402
from dgf_mav.mission.scenario import initial_positions, make_controller  # noqa: E402
from dgf_mav.sim import run_sim  # noqa: E402


def step_cost(n: int, repeats: int) -> tuple[float, float]:
    mission = load_mission(ROOT / "missions" / "two_holes.yaml")
    radius = 2.5 * np.sqrt(n)
    # Put the wall just beyond the swarm's front so β terms and both games are exercised.
    wall = radius + 20.0
    mission = mission.with_overrides(**{
        "swarm.count": n,
        "walls": [{"start": [wall, -10 * radius - 100], "end": [wall, 10 * radius + 100],
                   "holes": [{"name": "A", "center": [wall, 15.0], "width": 3.6},
                             {"name": "B", "center": [wall, -15.0], "width": 3.6}]}],
        "targets": {"A": [wall + 20, 15.0], "B": [wall + 20, -15.0]},
    })
    ctrl = make_controller(mission)
    q = initial_positions(mission)
    p = np.zeros_like(q)
    ctrl.step(q, p, 0.0)  # first step plays the first-level game
    times = []
    for k in range(repeats):
        t0 = time.perf_counter()
        out = ctrl.step(q, p, 0.05 * (k + 1))
        times.append(time.perf_counter() - t0)
        p = p + out.u * 0.05
        q = q + p * 0.05
    return statistics.median(times) * 1e3, min(times) * 1e3


def memory_at(n: int) -> float:
    tracemalloc.start()
    mission = load_mission(ROOT / "missions" / "two_holes.yaml").with_overrides(**{"swarm.count": n})
    ctrl = make_controller(mission)
    q = initial_positions(mission)
    p = np.zeros_like(q)
    for k in range(5):
        ctrl.step(q, p, 0.05 * k)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak / 2**20


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="8,28,100,1000,4000,10000")
    args = parser.parse_args()
    print(f"{'N':>6} {'median ms/step':>15} {'best ms/step':>13}")
    results = {}
    for n in (int(x) for x in args.sizes.split(",")):
        repeats = 200 if n <= 1000 else 30
        med, best = step_cost(n, repeats)
        results[n] = med
        print(f"{n:>6} {med:>15.3f} {best:>13.3f}", flush=True)
    if 1000 in results and 4000 in results:
        print(f"growth 1000 -> 4000: {results[4000] / results[1000]:.2f}x (N log N would be ~4.8x, N^2 16x)")
    print(f"peak traced memory, N=10000 controller + 5 steps: {memory_at(10000):.1f} MB; "
          f"process max RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")
    mission = load_mission(ROOT / "missions" / "two_holes_n28.yaml")
    walls = []
    for seed in range(3):
        t0 = time.perf_counter()
        metrics = run_sim(mission, seed=seed, settle_s=1e9)  # the full 160 s, no early stop
        walls.append(time.perf_counter() - t0)
    print(f"full N=28 paper mission, {metrics['steps']} steps of {mission.control.dt} s: "
          f"{min(walls):.3f} s best, {statistics.median(walls):.3f} s median wall time")


if __name__ == "__main__":
    main()
