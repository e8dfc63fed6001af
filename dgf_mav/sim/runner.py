"""Headless simulation: the core on ideal double integrators, as in the paper.

``q += p·dt + ½u·dt²; p += u·dt`` (semi-implicit), with the mission's speed and acceleration
limits applied as a vehicle would. A run ends by the same rule as a flight
(:class:`~dgf_mav.analysis.settle.SettleRule`): at ``duration`` or ``settle_s`` after every UAV
is through. Any :class:`~dgf_mav.core.interface.SwarmController` can be run (``controller=``).
"""
from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from dgf_mav.analysis.metrics import MetricsAccumulator
from dgf_mav.analysis.settle import SettleRule, crash_record_events
from dgf_mav.core.interface import ControllerFactory, SwarmController, resolve_controller
from dgf_mav.core.vectors import clamp_norm
from dgf_mav.mission import Mission
from dgf_mav.record import RecordWriter
from dgf_mav.mission.scenario import initial_positions, make_controller

__all__ = ["ProgressFn", "run_sim"]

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
    controller: SwarmController | ControllerFactory | None = None,
) -> dict[str, Any]:
    """Run one simulation and return its metrics (the metrics.json dict). ``controller``: an
    object or a factory ``(mission, n)``; default the mission's DGF (or ``algo``)."""
    started = time.perf_counter()
    if n is not None and n != mission.swarm.count:
        mission = mission.with_overrides(**{"swarm.count": n})
    if seed is not None and seed != mission.swarm.spawn.seed:
        mission = mission.with_overrides(**{"swarm.spawn.seed": seed})
    count = mission.swarm.count
    ctrl = resolve_controller(controller, mission, count, lambda m, k: make_controller(m, algo=algo, n=k))
    if controller is not None:
        algo = getattr(ctrl, "algo", type(ctrl).__name__)
    dt = mission.control.dt
    horizon = mission.control.duration_s if duration is None else duration
    steps = int(round(horizon / dt))
    max_speed, max_accel = mission.control.max_speed, mission.control.max_accel
    q = initial_positions(mission)
    p = np.zeros_like(q)
    metrics = MetricsAccumulator(mission, count)
    record = RecordWriter(out_dir, mission, count, hole_names=ctrl.hole_names) if out_dir is not None else None
    altitude = mission.swarm.altitude
    settle = SettleRule(settle_s)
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
            if settle.update(t, out.through) is not None:
                break
            u = clamp_norm(out.u, max_accel)
            q = q + p * dt + 0.5 * u * dt * dt
            p = clamp_norm(p + u * dt, max_speed)
        result = metrics.result(algo=algo, seed=mission.swarm.spawn.seed, mission=mission.name,
                                dt=dt, wall_time_s=round(time.perf_counter() - started, 4))
        if record is not None:
            for kind, data in crash_record_events(metrics):
                record.event(kind=kind, **data)
        return result
    finally:
        if record is not None:
            record.close(result)
