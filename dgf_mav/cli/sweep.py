"""``dgf-mav sweep``: many sims over a parameter grid (the paper's Fig. 5); the runs are in
:mod:`dgf_mav.sim.sweep`, this module parses arguments and shows progress."""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from dgf_mav.cli.args import add_common, default_out_dir, positive_float, positive_int
from dgf_mav.cli.sim import add_vehicle_args, vehicle_options
from dgf_mav.errors import InputError


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="many sims over a parameter grid (the paper's Fig. 5)",
                       description="Run the grid in parallel processes (or on a Dask cluster) and write "
                       "sweep.csv, sweep.json and passage_time.png.")
    p.add_argument("mission", help="mission YAML file")
    p.add_argument("--decision-distance", metavar="D1,D2,...", help="values of game.decision_distance (m)")
    p.add_argument("--n", metavar="N1,N2,...", help="swarm sizes (swarm.count)")
    p.add_argument("--seeds", metavar="SPEC", help="spawn seeds: 0-4 or 0,1,2 (default: the mission's seed)")
    p.add_argument("--set", metavar="KEY=V1,V2", action="append", default=[],
                   help="any numeric mission field by dotted path, e.g. game.hole_trigger=8,10 (repeatable)")
    p.add_argument("--algo", choices=("dgf", "flocking"), default="dgf")
    p.add_argument("--duration", type=positive_float, help="override control.duration_s (s)")
    p.add_argument("--workers", type=positive_int, help="worker processes (default: CPU count)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on an existing Dask cluster instead")
    p.add_argument("--records", action="store_true", help="keep every run's record under OUT/runs/")
    p.add_argument("--out", type=Path, help="output directory (default runs/sweep-<mission>-<UTC time>/)")
    add_vehicle_args(p)
    add_common(p)
    p.set_defaults(func=run_sweep)


def run_sweep(args: argparse.Namespace) -> int:
    from dgf_mav.cli.console import is_tty
    from dgf_mav.mission import load_mission
    from dgf_mav.sim.sweep import build_grid, parse_seeds, parse_set, parse_values, sweep

    mission = load_mission(args.mission)
    decision = parse_values(args.decision_distance, what="--decision-distance") if args.decision_distance else None
    if decision and any(v <= 0 for v in decision):
        raise InputError(f"--decision-distance: values must be positive, got {args.decision_distance}")
    counts = parse_values(args.n, what="--n") if args.n else None
    sets = [parse_set(text) for text in args.set]
    seeds = parse_seeds(args.seeds) if args.seeds else None
    grid = build_grid(mission, decision=decision, counts=counts, sets=sets, seeds=seeds)
    out = args.out or default_out_dir(f"sweep-{mission.name}")
    workers = args.workers or os.cpu_count() or 1
    total = len(grid.points)
    where = args.scheduler or f"{min(workers, total)} worker process(es)"
    if not args.quiet:
        print(f"sweep {mission.name}: {total} runs on {where}", file=sys.stderr, flush=True)
    reporter = _Progress(total, quiet=args.quiet, tty=is_tty())
    try:
        with reporter:
            result = sweep(mission, grid, out, algo=args.algo, duration=args.duration, workers=min(workers, total),
                           scheduler=args.scheduler, keep_records=args.records, on_done=reporter.update,
                           sim_options=vehicle_options(args))
    except OSError as err:
        raise InputError(f"--out {out}: {err.strerror or err}") from None
    ok = sum(1 for r in result.rows if r.get("success"))
    print(f"sweep {mission.name}: {total} runs, {ok} succeeded, {result.failed} errors")
    for path in (result.csv, result.json, result.plot):
        print(path)
    return 0


class _Progress:
    """A rich bar on a terminal; one line per finished run otherwise (grep-able in CI)."""

    def __init__(self, total: int, *, quiet: bool, tty: bool) -> None:
        self.total, self.quiet, self.tty = total, quiet, tty
        self._bar: Any = None
        self._task: Any = None

    def __enter__(self) -> "_Progress":
        if self.tty and not self.quiet:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

            self._bar = Progress(TextColumn("[bold]sweep"), BarColumn(), MofNCompleteColumn(),
                                 TextColumn("{task.fields[info]}"), TimeRemainingColumn(), transient=True)
            self._bar.__enter__()
            self._task = self._bar.add_task("sweep", total=self.total, info="")
        return self

    def __exit__(self, *exc: object) -> None:
        if self._bar is not None:
            self._bar.__exit__(*exc)

    def update(self, done: int, total: int, row: dict[str, Any]) -> None:
        params = " ".join(f"{k.rsplit('.', 1)[-1]}={v}" for k, v in row.items()
                          if "." in k and not isinstance(v, dict) and k != "per_hole")
        passage = row.get("passage_time_s")
        shown = f"{passage:.2f} s" if isinstance(passage, (int, float)) else "-"
        outcome = (f"error: {row['error']}" if row.get("error") else
                   f"passage {shown}, {'ok' if row.get('success') else 'FAILED'}")
        line = f"[{done}/{total}] {params} seed={row.get('seed')}: {outcome}"
        if self._bar is not None:
            self._bar.update(self._task, completed=done, info=line[:60])
        elif not self.quiet:
            print(f"sweep: {line}", file=sys.stderr, flush=True)
