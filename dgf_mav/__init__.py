"""dgf-mav: Dual-Game Flocking for MAVLink multicopter swarms.

What a Python user needs, importable from here::

    from dgf_mav import load_mission, run_sim, Flight, FlightOptions, read_record

    mission = load_mission("missions/two_holes.yaml")
    metrics = run_sim(mission, out_dir="runs/sim")            # the core on ideal vehicles
    record = read_record("runs/sim")                           # samples, events, metrics
    # over MAVLink (PX4, ArduPilot, the mock):  await Flight(mission, endpoints).run()

Bring your own algorithm: anything with ``step(q, p, t, active) -> StepOutput`` and
``hole_names`` (:class:`SwarmController`) flies in :func:`run_sim` and :class:`Flight` with the
same prediction, guidance and safety envelope as DGF (``controller=`` on both; see
``examples/custom_controller.py``). Errors: :mod:`dgf_mav.errors`, each with its exit code.

Names load lazily, so ``import dgf_mav`` (and the CLI's start) stays cheap.
"""
from __future__ import annotations

import importlib
from typing import Any

from dgf_mav import errors
from dgf_mav.errors import DgfMavError, InputError, InternalError, LinkError, MissionError

__version__ = "0.1.0"

_LAZY = {
    "load_mission": "dgf_mav.mission",
    "Mission": "dgf_mav.mission",
    "run_sim": "dgf_mav.sim",
    "Flight": "dgf_mav.flight.flight",
    "FlightOptions": "dgf_mav.flight.options",
    "Observer": "dgf_mav.flight.options",
    "read_record": "dgf_mav.record",
    "Record": "dgf_mav.record",
    "Endpoint": "dgf_mav.link.urls",
    "parse_urls": "dgf_mav.link.urls",
    "SwarmController": "dgf_mav.core.interface",
    "StepOutput": "dgf_mav.core.params",
    "MotionState": "dgf_mav.core.params",
    "make_controller": "dgf_mav.mission.scenario",
}

__all__ = ["DgfMavError", "InputError", "InternalError", "LinkError", "MissionError", "__version__", "errors",
           *sorted(_LAZY)]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'dgf_mav' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
