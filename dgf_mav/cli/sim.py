"""``dgf-mav sim``: one headless run of a mission on ideal double integrators."""
from __future__ import annotations

import argparse
from pathlib import Path

from dgf_mav.cli.args import add_common, default_out_dir, positive_float, positive_int
from dgf_mav.cli.console import progress_reporter, summary_lines
from dgf_mav.errors import InputError


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sim", help="headless simulation of a mission", description="Run a mission headless "
                       "on ideal double integrators and write metrics.json and the record.")
    p.add_argument("mission", help="mission YAML file")
    p.add_argument("--algo", choices=("dgf", "flocking"), default="dgf")
    p.add_argument("--n", type=positive_int, help="override swarm.count")
    p.add_argument("--seed", type=int, help="override swarm.spawn.seed")
    p.add_argument("--decision-distance", type=positive_float, help="override game.decision_distance (m)")
    p.add_argument("--duration", type=positive_float, help="override control.duration_s (s)")
    p.add_argument("--out", type=Path, help="record directory (default runs/<mission>-<UTC time>/)")
    add_common(p)
    p.set_defaults(func=run_sim_cmd)


def run_sim_cmd(args: argparse.Namespace) -> int:
    from dgf_mav.mission import load_mission
    from dgf_mav.sim import run_sim

    mission = load_mission(args.mission)
    if args.seed is not None and args.seed < 0:
        raise InputError("--seed must be >= 0")
    if args.decision_distance is not None:
        mission = mission.with_overrides(**{"game.decision_distance": args.decision_distance})
    out = args.out or default_out_dir(mission.name)
    with progress_reporter(f"sim {mission.name}", quiet=args.quiet) as progress:
        metrics = run_sim(mission, algo=args.algo, seed=args.seed, n=args.n, duration=args.duration,
                          out_dir=out, progress=progress)
    for line in summary_lines(metrics):
        print(line)
    print(f"  record: {out}/")
    return 0 if metrics["success"] else 1
