"""``dgf-mav sim``: one headless run of a mission, on ideal double integrators or (``--vehicle``)
on a real autopilot's identified response behind a modelled link."""
from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from dgf_mav.cli.args import (
    add_common,
    default_out_dir,
    fraction,
    milliseconds,
    positive_float,
    positive_int,
    speed_spread,
)
from dgf_mav.cli.console import progress_reporter, summary_lines
from dgf_mav.errors import InputError


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sim", help="headless simulation of a mission", description="Run a mission headless "
                       "on ideal double integrators (or, with --vehicle, on an autopilot's identified velocity "
                       "response through the flight's own predictor and guidance) and write metrics.json and "
                       "the record.")
    p.add_argument("mission", help="mission YAML file")
    p.add_argument("--algo", choices=("dgf", "flocking"), default="dgf")
    p.add_argument("--n", type=positive_int, help="override swarm.count")
    p.add_argument("--seed", type=int, help="override swarm.spawn.seed")
    p.add_argument("--decision-distance", type=positive_float, help="override game.decision_distance (m)")
    p.add_argument("--duration", type=positive_float, help="override control.duration_s (s)")
    p.add_argument("--out", type=Path, help="record directory (default runs/<mission>-<UTC time>/)")
    add_vehicle_args(p)
    add_common(p)
    p.set_defaults(func=run_sim_cmd)


def add_vehicle_args(p: argparse.ArgumentParser) -> None:
    """--vehicle and its link, shared by sim and sweep."""
    v = p.add_argument_group("vehicles with a real response (faster than real time, no sockets)")
    v.add_argument("--vehicle", metavar="PROFILE", help="velocity response to fly: px4_sih, ardupilot_copter, "
                   "ideal (first-order 0.2 s) or a profile YAML (dgf-mav identify writes one)")
    v.add_argument("--telemetry-age", type=milliseconds, default=30.0, metavar="MS",
                   help="age of telemetry when the controller reads it (default 30 ms)")
    v.add_argument("--uplink", type=milliseconds, default=10.0, metavar="MS", help="setpoint delay (default 10 ms)")
    v.add_argument("--loss", type=fraction, default=0.0, metavar="P",
                   help="independent loss of each telemetry sample and setpoint (0-1)")
    v.add_argument("--predictor", choices=("model", "lag", "cv", "none"), default="model",
                   help="the flight's state predictor (default model)")
    v.add_argument("--report-bias", type=speed_spread, default=0.0, metavar="M/S",
                   help="std of the vehicles' reported velocity against their own motion, correlated "
                        "over 3 s (real PX4 SIH: about 0.2; default 0)")


def vehicle_options(args: argparse.Namespace) -> dict[str, Any]:
    """``run_sim`` keywords for --vehicle (empty without it); a bad profile is one line, exit 2."""
    if args.vehicle is None:
        return {}
    from dgf_mav.sim.vehicles import LinkModel
    from mock_autopilot.response import load_response

    try:
        load_response(args.vehicle)
    except ValueError as err:
        raise InputError(f"--vehicle: {err}") from None
    try:
        link = LinkModel(age=args.telemetry_age / 1000.0, uplink=args.uplink / 1000.0, loss=args.loss,
                         report_bias=args.report_bias)
    except ValueError as err:
        raise InputError(f"--vehicle: {err}") from None
    return {"vehicle": args.vehicle, "link": link, "predictor": args.predictor}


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
                          out_dir=out, progress=progress, **vehicle_options(args))
    for line in summary_lines(metrics):
        print(line)
    print(f"  record: {out}/")
    return 0 if metrics["success"] else 1
