"""Headless simulation: the core on ideal double integrators, as in the paper, or on vehicles
with a real autopilot's identified response behind a modelled link (``vehicle=``, see
:mod:`dgf_mav.sim.vehicles`).

Ideal: ``q += p·dt + ½u·dt²; p += u·dt`` (semi-implicit), with the mission's speed and
acceleration limits applied as a vehicle would. A run ends by the same rule as a flight
(:class:`~dgf_mav.analysis.settle.SettleRule`): at ``duration`` or ``settle_s`` after every UAV
is through. Any :class:`~dgf_mav.core.interface.SwarmController` can be run (``controller=``).
"""
from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from dgf_mav.analysis.metrics import MetricsAccumulator
from dgf_mav.analysis.settle import SettleRule, crash_record_events
from dgf_mav.core.interface import ControllerFactory, SwarmController, resolve_controller
from dgf_mav.mission import Mission
from dgf_mav.record import RecordWriter
from dgf_mav.mission.scenario import initial_positions, make_controller
from dgf_mav.sim.vehicles import IdealSwarm, LinkModel, ResponseSwarm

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
    vehicle: str | None = None,
    link: LinkModel = LinkModel(),
    predictor: str = "model",
) -> dict[str, Any]:
    """Run one simulation and return its metrics (the metrics.json dict). ``controller``: an
    object or a factory ``(mission, n)``; default the mission's DGF (or ``algo``). ``vehicle``:
    a response profile (``px4_sih``, ``ardupilot_copter``, a file, ``ideal``) flown through
    the flight's control cycle and ``link``; ``None`` is the paper's double integrators."""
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
    q0 = initial_positions(mission)
    if vehicle is None:
        swarm: IdealSwarm | ResponseSwarm = IdealSwarm(mission, ctrl, q0)
    else:
        swarm = ResponseSwarm(mission, ctrl, q0, vehicle=vehicle, link=link, predictor=predictor,
                              seed=mission.swarm.spawn.seed)
    metrics = MetricsAccumulator(mission, count)
    record = RecordWriter(out_dir, mission, count, hole_names=ctrl.hole_names) if out_dir is not None else None
    altitude = mission.swarm.altitude
    settle = SettleRule(settle_s)
    every = max(1, steps // 200)
    result: dict[str, Any] | None = None
    try:
        for k in range(steps + 1):
            t = k * dt
            out = swarm.control(t)
            q, p = swarm.q, swarm.p
            metrics.update(t, q, p=p)
            if record is not None:
                record.append(t, q, p, altitude, out.state, out.hole, out.through, out.u_alpha, out.u_beta,
                              out.u_gamma)
                for ev in out.events:
                    record.event(**ev)
            if progress is not None and k % every == 0:
                progress(t, horizon, int(out.through.sum()), count)
            if settle.update(t, out.through, gathered=metrics.in_target) is not None:
                break
            swarm.advance()
        result = metrics.result(algo=algo, seed=mission.swarm.spawn.seed, mission=mission.name,
                                dt=dt, wall_time_s=round(time.perf_counter() - started, 4), **swarm.summary())
        if record is not None:
            for kind, data in crash_record_events(metrics):
                record.event(kind=kind, **data)
        return result
    finally:
        if record is not None:
            record.close(result)
