"""Parameter sweeps (``dgf-mav sweep``): many headless sims, one table, one Fig. 5 plot.

:mod:`grid` parses and checks the grid, :mod:`run` executes points on local processes or a
Dask cluster, :mod:`output` writes ``sweep.csv``, ``sweep.json`` and ``passage_time.png``.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from dgf_mav.sim.sweep.grid import Grid, build_grid, parse_seeds, parse_set, parse_values
from dgf_mav.sim.sweep.output import plot_passage, write_table
from dgf_mav.sim.sweep.run import run_dask, run_local, run_point

__all__ = ["Grid", "SweepResult", "build_grid", "parse_seeds", "parse_set", "parse_values", "run_point", "sweep"]


@dataclass(frozen=True)
class SweepResult:
    rows: list[dict[str, Any]]
    csv: Path
    json: Path
    plot: Path

    @property
    def failed(self) -> int:
        return sum(1 for r in self.rows if r.get("error"))


def sweep(mission: Any, grid: Grid, out: Path, *, algo: str = "dgf", duration: float | None = None,
          workers: int = 1, scheduler: str | None = None, keep_records: bool = False,
          on_done: Callable[[int, int, dict[str, Any]], None] | None = None,
          sim_options: dict[str, Any] | None = None) -> SweepResult:
    """Run every grid point; rows come back in grid order whatever order runs finish in.
    ``sim_options``: further ``run_sim`` keywords for every run (``vehicle``, ``link``, ``predictor``)."""
    out.mkdir(parents=True, exist_ok=True)
    data = mission.model_dump(mode="json")
    points = grid.points
    jobs = [(data, point, algo, duration, str(out / "runs" / f"{i:04d}") if keep_records else None, sim_options)
            for i, point in enumerate(points)]
    rows: list[dict[str, Any] | None] = [None] * len(points)
    finished = 0

    def done(i: int, row: dict[str, Any]) -> None:
        nonlocal finished
        rows[i] = row
        finished += 1
        if on_done is not None:
            on_done(finished, len(points), row)

    if scheduler:
        run_dask(jobs, scheduler, done)
    else:
        run_local(jobs, workers, done)
    complete = [r for r in rows if r is not None]
    csv_path, json_path = write_table(complete, list(grid.axes), out)
    plot = plot_passage(complete, grid.axes, f"{mission.name} [{algo}]", out / "passage_time.png")
    return SweepResult(rows=complete, csv=csv_path, json=json_path, plot=plot)
