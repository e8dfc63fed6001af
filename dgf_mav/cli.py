"""``dgf-mav``: thin argument parsing; every error is mapped to an exit code here, once.

Exit codes (DESIGN.md): 0 success · 1 ran but did not succeed · 2 bad input · 3 link failure.
Errors are one line on stderr; ``--debug`` shows the traceback.
"""
from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

from dgf_mav import __version__
from dgf_mav.cli_args import default_out_dir, positive_float, positive_int
from dgf_mav.console import progress_reporter, summary_lines
from dgf_mav.errors import DgfMavError, InputError


class _Parser(argparse.ArgumentParser):
    """argparse that exits 2 with one line, like every other input error."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def add_common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quiet", action="store_true", help="only errors and the final summary")
    parser.add_argument("--debug", action="store_true", help="show tracebacks")


def add_sim_parser(sub: argparse._SubParsersAction) -> None:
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


# Subcommands that live in their own modules; each exposes add_<name>_parser and is optional
# only in the sense that the CLI still works for the others if one fails to import.
_EXTERNAL = (
    ("dgf_mav.fly_cli", "add_fly_parser"),
    ("dgf_mav.report_cli", "add_sweep_parser"),
    ("dgf_mav.report_cli", "add_report_parser"),
)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="dgf-mav", description="Dual-Game Flocking for MAVLink multicopter swarms.")
    parser.add_argument("--version", action="version", version=f"dgf-mav {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    add_sim_parser(sub)
    for module, func in _EXTERNAL:
        try:
            getattr(importlib.import_module(module), func)(sub)
        except (ImportError, AttributeError):
            continue
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    debug = getattr(args, "debug", False)
    try:
        return int(args.func(args))
    except DgfMavError as err:
        if debug:
            raise
        print(f"dgf-mav: error: {err}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        print("dgf-mav: interrupted", file=sys.stderr)
        return 130
    except Exception as err:  # a bug: still one line unless --debug
        if debug:
            raise
        print(f"dgf-mav: internal error: {type(err).__name__}: {err} (run with --debug for details)",
              file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
