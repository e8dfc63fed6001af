"""What a flight can be told before it starts (:class:`FlightOptions`) and what may watch it
(:class:`Observer`): the pieces other packages (CLI, MQTT, the web view, tests) need without
importing the flight machinery."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

from dgf_mav.link.codec import DISABLED, SigningConfig
from dgf_mav.link.commands import RetryPolicy

__all__ = ["OPERATOR_COMMANDS", "FlightOptions", "Observer"]

# The operator's commands, by name, for every channel that carries them (MQTT, web view, tests).
OPERATOR_COMMANDS = ("pause", "resume", "abort", "land")


class Observer(Protocol):
    """What the MQTT bridge, the web view or a test implements to watch a flight.

    Both calls run on the control loop's thread and must not block: queue and return. An
    observer that raises is counted (``observer_errors`` in metrics.json), never fatal."""

    def on_state(self, snapshot: dict[str, Any]) -> None: ...

    def on_event(self, event: dict[str, Any]) -> None: ...


@dataclass(frozen=True)
class FlightOptions:
    time_scale: float = 1.0
    predictor: str = "model"  # model (velocity lag, Smith-style) | cv | none (--no-predict)
    tau: float = 0.2  # vehicle velocity time constant assumed by the model predictor, s
    vehicle_accel: float = 5.0  # vehicle acceleration limit assumed by the predictor, m/s²
    algo: str = "dgf"
    sysid: int = 255
    compid: int = 190
    signing: SigningConfig = DISABLED
    ready_timeout_s: float = 30.0  # wall seconds: how long to wait for every vehicle
    land: bool = False
    position_hz: float = 50.0
    # mission s without a cycle before the loop stops streaming for good; None: the vehicles' own
    # offboard-loss timeout (shortest COM_OF_LOSS_T / GUID_TIMEOUT read by the backstop audit, else 1 s)
    stall_limit_s: float | None = None
    safe_stop_timeout_s: float = 15.0  # wall s: the safe stop never takes longer
    settle_s: float = 10.0  # mission s after all are through before the flight ends
    offboard_warmup_s: float = 1.2  # mission s of setpoints before OFFBOARD (PX4 wants > 1 s)
    climb_tolerance_m: float = 0.5
    climb_timeout_s: float = 60.0  # mission s
    land_timeout_s: float = 90.0  # mission s
    state_rate_hz: float = 10.0  # observer snapshots, wall Hz
    retry: RetryPolicy = field(default_factory=RetryPolicy)
