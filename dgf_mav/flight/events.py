"""The flight's one event path: every event goes to the record, the observer and (if it matters
to the operator) the terminal, in that order, stamped with mission and flight time.

Why one place: an event that reaches MQTT but not the record (or the other way round) makes
a post-mortem disagree with what the operator saw. Observer failures are counted, not raised:
a broken dashboard must not stop a swarm, but the count shows up in metrics.json.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

from dgf_mav.flight.options import Observer
from dgf_mav.flight.status import StatusView
from dgf_mav.record import RecordWriter

__all__ = ["EventLog", "LOUD", "WARN"]

SAFETY = {"geofence_breach", "altitude_limit", "separation_hold", "sysid_collision", "foreign_vehicle",
          "telemetry_rejected", "param_unsafe", "battery_low"}
LOUD = {"ready", "offboard_refused", "armed", "climb", "start", "dgf_end", "hold", "land", "landed", "stale",
        "failsafe", "vehicle_back", "stall", "abort", "pause", "resume", "hold_failed", "climb_timeout",
        "command_rejected", "vehicle_reboot", "internal_error", *SAFETY}
WARN = {"stale", "failsafe", "vehicle_back", "stall", "abort", "hold_failed", "climb_timeout", "command_rejected",
        "vehicle_reboot", "internal_error", *SAFETY}


class EventLog:
    """Fan-out of flight events; ``mission_t`` and ``flight_t`` are read at emit time."""

    def __init__(self, *, mission_t: Callable[[], float], flight_t: Callable[[], float],
                 status: StatusView, observer: Observer | None = None) -> None:
        self._mission_t = mission_t
        self._flight_t = flight_t
        self.status = status
        self.observer = observer
        self.record: RecordWriter | None = None
        self.observer_errors = 0
        self.last_observer_error: str | None = None

    def emit(self, kind: str, *, t: float | None = None, **data: Any) -> dict[str, Any]:
        t = self._mission_t() if t is None else t
        event = {"t": round(float(t), 4), "kind": kind, "flight_t": round(self._flight_t(), 3), **data}
        if self.record is not None and not self.record.closed:
            self.record.event(t, kind, **{k: v for k, v in event.items() if k not in ("t", "kind")})
        self.notify(event)
        if kind in LOUD:
            detail = " ".join(f"{k}={v}" for k, v in data.items())
            self.status.log(f"[{self._flight_t():7.1f}s] {kind} {detail}".rstrip(), warning=kind in WARN)
        return event

    def notify(self, event: dict[str, Any]) -> None:
        """Pass an event to the observer only (e.g. the final ``end`` after the record is closed)."""
        if self.observer is not None:
            try:
                self.observer.on_event(event)
            except Exception as err:  # noqa: BLE001 - an observer bug is counted, never fatal
                self._observer_failed(err)

    def state(self, snapshot: dict[str, Any]) -> None:
        if self.observer is not None:
            try:
                self.observer.on_state(snapshot)
            except Exception as err:  # noqa: BLE001 - see notify
                self._observer_failed(err)

    def _observer_failed(self, err: Exception) -> None:
        self.observer_errors += 1
        if self.last_observer_error is None:
            self.status.log(f"observer error (counted, flight goes on): {type(err).__name__}: {err}", warning=True)
        self.last_observer_error = f"{type(err).__name__}: {err}"
