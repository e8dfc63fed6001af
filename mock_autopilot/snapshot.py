"""What a test may read of a mock vehicle at one instant, in the mission frame."""
from __future__ import annotations

from dataclasses import dataclass

__all__ = ["VehicleState"]


@dataclass(frozen=True)
class VehicleState:
    """A snapshot for assertions; positions in the mission frame (NED metres about origin)."""

    sysid: int
    position: tuple[float, float, float]
    local_position: tuple[float, float, float]
    velocity: tuple[float, float, float]
    mode: int
    mode_name: str
    armed: bool
    landed: bool
    alive: bool
    sim_time: float
