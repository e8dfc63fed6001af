"""Passage figures of both passage schemes (pipelined, paper) over missions and seeds.

Run: ``python benchmarks/passage.py`` (default: the bundled two-hole missions at N=8, 28, 50
and 100, seeds 0-4) or pick with ``--cases two_holes_n28,three_holes --seeds 0-9``. Extra
cases: ``random:N`` is a random layout per seed (wall distance, hole count, positions and
widths drawn from the seed), ``off_centre`` two holes of different widths well to one side
of the swarm, ``name@N`` overrides the UAV count. Every run is an ideal
double-integrator simulation (``dgf-mav sim``); the table has success, passage time (mean,
min, max over the runs that got everyone through), minimum pair distance after the first
10 s, maximum hole occupancy, collisions, wall contacts and push-backs, and the ratio of the
mean passage times (pipelined / paper). Runs go to a process pool (``--jobs``).
"""
from __future__ import annotations

import argparse
import statistics
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dgf_mav.mission import Mission, load_mission, parse_mission
from dgf_mav.sim.runner import run_sim

DEFAULT_CASES = "two_holes,two_holes_n28,two_holes@50,two_holes@100"
SCHEMES = ("pipelined", "paper")


def random_layout(n: int, seed: int) -> dict[str, Any]:
    """A wall 40-70 m ahead with 2-3 holes at random positions and widths (>= 3.6 m)."""
    rng = np.random.default_rng(1000 + seed)
    north = float(rng.uniform(40.0, 70.0))
    count = int(rng.integers(2, 4))
    centres: list[float] = []
    while len(centres) < count:
        c = float(rng.uniform(-40.0, 40.0))
        if all(abs(c - o) >= 20.0 for o in centres):
            centres.append(c)
    holes = [{"name": f"H{k}", "center": [north, c], "width": round(float(rng.uniform(3.6, 4.6)), 2)}
             for k, c in enumerate(sorted(centres))]
    depth = float(rng.uniform(20.0, 40.0))
    return {
        "name": f"random_{seed}",
        "swarm": {"count": n, "spawn": {"seed": seed}},
        "walls": [{"start": [north, -120.0], "end": [north, 120.0], "holes": holes}],
        "targets": {h["name"]: [north + depth, h["center"][1]] for h in holes},
    }


def case_mission(case: str, seed: int) -> tuple[Mission, int | None, float | None]:
    """Mission, UAV count override and duration for one case name and seed."""
    if case == "off_centre":
        return load_mission(ROOT / "missions" / "off_centre.yaml"), None, 300.0
    if case.startswith("random:"):
        n = int(case.split(":", 1)[1])
        return parse_mission(random_layout(n, seed)), None, 120.0 + 6.0 * n
    name, _, count = case.partition("@")
    mission = load_mission(ROOT / "missions" / f"{name}.yaml")
    n = int(count) if count else None
    size = n or mission.swarm.count
    duration = max(mission.control.duration_s, 60.0 + 6.0 * size)
    return mission, n, duration


def one_run(job: tuple[str, str, int]) -> dict[str, Any]:
    case, scheme, seed = job
    mission, n, duration = case_mission(case, seed)
    mission = mission.with_overrides(**{"game.mode": scheme})
    m = run_sim(mission, seed=seed, n=n, duration=duration)
    m.update(case=case, scheme=scheme)
    return m


def summarise(runs: list[dict[str, Any]]) -> dict[str, Any]:
    times = [r["passage_time_s"] for r in runs if r["passage_time_s"] is not None]
    pairs = [r["min_pair_distance_m"] for r in runs if r["min_pair_distance_m"] is not None]
    return {
        "success": f"{sum(r['success'] for r in runs)}/{len(runs)}",
        "mean": statistics.mean(times) if times else None,
        "min": min(times) if times else None,
        "max": max(times) if times else None,
        "min_pair": min(pairs) if pairs else None,
        "occupancy": max(r["max_hole_occupancy"] for r in runs),
        "collisions": sum(r["collisions"] for r in runs),
        "walls": sum(r["wall_crashes"] for r in runs),
        "pushed": sum(r["pushed_back"] for r in runs),
    }


def fmt(value: float | None, spec: str = ".1f") -> str:
    return "-" if value is None else format(value, spec)


def seeds_from(text: str) -> list[int]:
    if "-" in text:
        lo, hi = (int(x) for x in text.split("-", 1))
        return list(range(lo, hi + 1))
    return [int(x) for x in text.split(",")]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default=DEFAULT_CASES)
    parser.add_argument("--schemes", default=",".join(SCHEMES))
    parser.add_argument("--seeds", default="0-4")
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    cases = [c for c in args.cases.split(",") if c]
    schemes = [s for s in args.schemes.split(",") if s]
    seeds = seeds_from(args.seeds)
    jobs = [(c, s, k) for c in cases for s in schemes for k in seeds]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        results = list(pool.map(one_run, jobs))
    print(f"seeds {args.seeds}; passage s over runs with everyone through; min pair after 10 s")
    header = (f"{'case':<16} {'scheme':<10} {'success':>7} {'mean':>6} {'min':>6} {'max':>6} "
              f"{'min pair':>8} {'occ':>3} {'coll':>4} {'wall':>4} {'push':>4}")
    print(header)
    print("-" * len(header))
    means: dict[tuple[str, str], float | None] = {}
    for case in cases:
        for scheme in schemes:
            runs = [r for r in results if r["case"] == case and r["scheme"] == scheme]
            s = summarise(runs)
            means[case, scheme] = s["mean"]
            print(f"{case:<16} {scheme:<10} {s['success']:>7} {fmt(s['mean']):>6} {fmt(s['min']):>6} "
                  f"{fmt(s['max']):>6} {fmt(s['min_pair'], '.2f'):>8} {s['occupancy']:>3} "
                  f"{s['collisions']:>4} {s['walls']:>4} {s['pushed']:>4}", flush=True)
    if set(SCHEMES) <= set(schemes):
        print()
        for case in cases:
            a, b = means[case, "pipelined"], means[case, "paper"]
            if a is not None and b is not None:
                print(f"{case:<16} pipelined / paper mean passage: {a / b:.2f}")


if __name__ == "__main__":
    main()
