"""Headless simulation: the core on ideal double integrators, as in the paper.

``q += p·dt + ½u·dt²; p += u·dt`` (semi-implicit, ALGORITHM.md), with the mission's speed and
acceleration limits applied as a vehicle would. A run ends at ``duration`` or ``settle_s``
after every UAV is through, whichever is first: nothing happens after that but hovering.
"""
from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from dgf_mav.analysis.metrics import MetricsAccumulator
from dgf_mav.core.vectors import clamp_norm
from dgf_mav.mission import Mission
from dgf_mav.record import RecordWriter
from dgf_mav.mission.scenario import initial_positions, make_controller

ProgressFn = Callable[[float, float, int, int], None]  # (t, duration, passed, n)


def run_sim(
    mission: Mission,
    *,
    algo: str = "dgf",
    seed: int | None = None,
    n: int | None = None,
    duration: float | None = None,
    out_dir: str | Path | None = None,
    progress: ProgressFn | None = None,
    settle_s: float = 10.0,
) -> dict[str, Any]:
    """Run one simulation and return its metrics (the metrics.json dict)."""
    started = time.perf_counter()
    if n is not None and n != mission.swarm.count:
        mission = mission.with_overrides(**{"swarm.count": n})
    if seed is not None and seed != mission.swarm.spawn.seed:
        mission = mission.with_overrides(**{"swarm.spawn.seed": seed})
    count = mission.swarm.count
    ctrl = make_controller(mission, algo=algo)
    dt = mission.control.dt
    horizon = mission.control.duration_s if duration is None else duration
    steps = int(round(horizon / dt))
    max_speed, max_accel = mission.control.max_speed, mission.control.max_accel
    q = initial_positions(mission)
    p = np.zeros_like(q)
    metrics = MetricsAccumulator(mission, count)
    record = RecordWriter(out_dir, mission, count, hole_names=ctrl.hole_names) if out_dir is not None else None
    altitude = mission.swarm.altitude
    done_since: float | None = None
    every = max(1, steps // 200)
    result: dict[str, Any] | None = None
    try:
        for k in range(steps + 1):
            t = k * dt
            out = ctrl.step(q, p, t)
            metrics.update(t, q)
            if record is not None:
                record.append(t, q, p, altitude, out.state, out.hole, out.through, out.u_alpha, out.u_beta,
                              out.u_gamma)
                for ev in out.events:
                    record.event(**ev)
            if progress is not None and k % every == 0:
                progress(t, horizon, int(out.through.sum()), count)
            if out.through.all():
                done_since = t if done_since is None else done_since
                if t - done_since >= settle_s:
                    break
            else:
                done_since = None
            u = clamp_norm(out.u, max_accel)
            q = q + p * dt + 0.5 * u * dt * dt
            p = clamp_norm(p + u * dt, max_speed)
        result = metrics.result(algo=algo, seed=mission.swarm.spawn.seed, mission=mission.name,
                                dt=dt, wall_time_s=round(time.perf_counter() - started, 4))
        if record is not None:
            for ev in metrics.crash_events:
                record.event(kind="wall_contact" if ev["kind"] == "contact" else "wall_crash",
                             **{k: v for k, v in ev.items() if k != "kind"})
        return result
    finally:
        if record is not None:
            record.close(result)
