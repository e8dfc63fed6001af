"""``dgf-mav report DIR``: figures from a record; the drawing is in :mod:`dgf_mav.analysis.report`."""
from __future__ import annotations

import argparse
from pathlib import Path

from dgf_mav.cli.args import add_common


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("report", help="figures from a sim or fly record",
                       description="Draw trajectories, snapshots, speeds, control terms, distances and the "
                       "hole timeline of a record directory (also a partial one), and animate it.")
    p.add_argument("record", metavar="DIR", type=Path, help="record directory (has samples.json)")
    p.add_argument("--format", choices=("png", "svg", "pdf"), default="png")
    p.add_argument("--out", type=Path, help="where to write the figures (default DIR/report/)")
    p.add_argument("--no-animation", action="store_true",
                   help="skip animation.gif (and animation.mp4, written where ffmpeg is installed)")
    add_common(p)
    p.set_defaults(func=run_report)


def run_report(args: argparse.Namespace) -> int:
    from dgf_mav.analysis.report import write_report

    for path in write_report(args.record, fmt=args.format, out_dir=args.out, animation=not args.no_animation):
        print(path)
    return 0
