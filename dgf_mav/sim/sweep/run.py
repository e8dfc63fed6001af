"""Running grid points in parallel: local worker processes, or an existing Dask cluster.

Each point is a plain dict and the mission travels as its JSON dump, so the same picklable
function serves ``ProcessPoolExecutor`` and ``distributed.Client``. A run that raises becomes
a row with ``error``; one bad corner of the grid must not cost the other runs.
"""
from __future__ import annotations

import os
import time
import traceback
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any, Callable

from dgf_mav.errors import InputError


def run_point(mission_data: dict[str, Any], point: dict[str, Any], algo: str, duration: float | None,
              record_dir: str | None, sim_options: dict[str, Any] | None = None) -> dict[str, Any]:
    """One simulation; never raises (workers must come back with a row)."""
    started = time.perf_counter()
    row: dict[str, Any] = dict(point)
    try:
        from dgf_mav.mission import parse_mission
        from dgf_mav.sim import run_sim

        mission = parse_mission(mission_data, source="<sweep>")
        overrides = {k: v for k, v in point.items() if k != "seed"}
        if overrides:
            mission = mission.with_overrides(**overrides)
        metrics = run_sim(mission, algo=algo, seed=int(point["seed"]), duration=duration, out_dir=record_dir,
                          **(sim_options or {}))
        row.update(metrics)
        row["error"] = None
    except BaseException as err:  # noqa: BLE001 - a worker must always return its row
        if isinstance(err, KeyboardInterrupt):
            raise
        last = traceback.extract_tb(err.__traceback__)[-1:] if err.__traceback__ else []
        where = f" at {Path(last[0].filename).name}:{last[0].lineno}" if last else ""
        row["error"] = f"{type(err).__name__}: {err}{where}".replace("\n", " ")
        row["success"] = False
    row["run_wall_s"] = round(time.perf_counter() - started, 3)
    return row


Done = Callable[[int, dict[str, Any]], None]


def run_local(jobs: list[tuple[Any, ...]], workers: int, on_done: Done) -> None:
    """``jobs[i]`` are ``run_point`` arguments; ``on_done(i, row)`` as each finishes."""
    if workers == 1:  # no pool: easier to debug, and no start-up cost for tiny grids
        for i, args in enumerate(jobs):
            on_done(i, run_point(*args))
        return
    with ProcessPoolExecutor(max_workers=workers) as pool:
        pending: dict[Future, int] = {pool.submit(run_point, *args): i for i, args in enumerate(jobs)}
        try:
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    i = pending.pop(fut)
                    on_done(i, _result(fut, jobs[i][1]))
        except KeyboardInterrupt:
            for fut in pending:
                fut.cancel()
            raise


def run_dask(jobs: list[tuple[Any, ...]], address: str, on_done: Done) -> None:
    """Same grid on an existing cluster; the workers must have dgf-mav installed."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise InputError("--scheduler needs dask[distributed] (pip install 'dgf-mav[dask]')") from None
    if not address.startswith(("tcp://", "tls://", "inproc://", "ws://", "wss://")):
        raise InputError(f"--scheduler: expected tcp://HOST:PORT, got {address!r}")
    try:
        client = Client(address, timeout="5s")
    except (OSError, TimeoutError) as err:
        raise InputError(f"--scheduler {address}: cannot reach the Dask scheduler: {err}") from None
    with client:
        futures = [client.submit(run_point, *args, pure=False, key=f"dgf-sweep-{os.getpid()}-{i}")
                   for i, args in enumerate(jobs)]
        index = {f.key: i for i, f in enumerate(futures)}
        for fut in as_completed(futures):
            i = index[fut.key]
            try:
                row = fut.result()
            except Exception as err:  # the worker died, not the sim
                row = {**jobs[i][1], "success": False, "error": f"worker lost: {type(err).__name__}: {err}"}
            on_done(i, row)


def _result(fut: Future, point: dict[str, Any]) -> dict[str, Any]:
    try:
        return fut.result()
    except Exception as err:  # e.g. BrokenProcessPool: a worker was killed (OOM)
        return {**point, "success": False, "error": f"worker lost: {type(err).__name__}: {err}"}
