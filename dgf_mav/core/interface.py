"""The controller interface: what ``sim`` and ``fly`` need from a swarm controller.

DGF and Olfati-Saber flocking (:class:`dgf_mav.core.dgf.Controller`) implement it, and so can
any other algorithm. A controller sees the swarm as arrays in the mission frame and returns
accelerations; everything around it stays the same whichever controller flies: in ``sim`` the
double-integrator plant, over MAVLink the predictor (states at the time the setpoint takes
effect), guidance (acceleration to velocity setpoint, speed and acceleration limits), the
safety envelope (geofence, altitude, separation) and the vehicle-side backstops.

``step(q, p, t, active)``:

* ``q`` (N,2) positions [north, east], metres; ``p`` (N,2) velocities, m/s;
* ``t`` game time in seconds (stops while the operator pauses);
* ``active`` (N,) bool or ``None``: vehicles still in the game (an excluded vehicle's row is
  its last known state and must not be steered or relied on).

It returns a :class:`~dgf_mav.core.params.StepOutput`: ``u`` (N,2) commanded acceleration,
m/s²; ``state`` (N,) motion-state code (0 flock … 4 wait, see
:class:`~dgf_mav.core.params.MotionState`; a controller without states returns zeros);
``hole`` (N,) assigned hole index or -1; ``through`` (N,) bool: past the last wall (the flight
ends once all are through); the three term magnitudes (zeros if the controller has no such
split) and a list of ``events`` dicts (``{"kind": ..., "t": ...}``) for the record.

``hole_names`` names the holes ``hole`` indexes (an empty list is fine).
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np

from dgf_mav.core.params import StepOutput

__all__ = ["ControllerFactory", "SwarmController", "resolve_controller"]


@runtime_checkable
class SwarmController(Protocol):
    """Anything with this ``step`` and ``hole_names`` flies in ``sim`` and over MAVLink."""

    @property
    def hole_names(self) -> list[str]: ...

    def step(self, q: np.ndarray, p: np.ndarray, t: float, active: np.ndarray | None = None) -> StepOutput: ...


# ``factory(mission, n)`` -> controller for ``n`` vehicles of ``mission`` (a Mission object).
ControllerFactory = Callable[[Any, int], SwarmController]


def resolve_controller(controller: SwarmController | ControllerFactory | None, mission: Any, n: int,
                       default: ControllerFactory) -> SwarmController:
    """The controller to fly: the given object, what the given factory makes, or ``default``'s."""
    if controller is None:
        return default(mission, n)
    if not isinstance(controller, type) and isinstance(controller, SwarmController):
        return controller  # an instance (a class is a factory: ``MyController(mission, n)``)
    if callable(controller):
        made = controller(mission, n)
        if not isinstance(made, SwarmController):
            raise TypeError(f"controller factory returned {type(made).__name__}, which lacks step()/hole_names")
        return made
    raise TypeError(f"controller must have step() and hole_names, or be a factory; got {type(controller).__name__}")
