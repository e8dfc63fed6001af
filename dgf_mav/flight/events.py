"""The flight's one event path: every event goes to the record, the observer and (if it matters
to the operator) the terminal, in that order, stamped with mission and flight time.

Why one place: an event that reaches MQTT but not the record (or the other way round) makes
a post-mortem disagree with what the operator saw. Observer failures are counted, not raised:
a broken dashboard must not stop a swarm, but the count and the last error show up in
metrics.json. The record and the status line are different: a failure there goes to
``on_sink_error`` (the flight's supervisor), which makes the safe stop.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

from dgf_mav.flight.options import Observer
from dgf_mav.flight.status import StatusView
from dgf_mav.record import RecordWriter

__all__ = ["EventLog", "LOUD", "WARN"]

SAFETY = {"geofence_breach", "altitude_limit", "separation_hold", "sysid_collision", "foreign_vehicle",
          "telemetry_rejected", "param_unsafe", "fence_rejected", "battery_low"}
LOUD = {"ready", "ready_wait", "offboard_refused", "armed", "climb", "start", "dgf_end", "hold", "land", "landed", "stale",
        "failsafe", "vehicle_back", "stall", "abort", "pause", "resume", "hold_failed", "climb_timeout",
        "command_rejected", "vehicle_reboot", "internal_error", "autopilot_refused", "safe_stop_timeout",
        "vehicle_clock_slow", "vehicle_clock_ok", "overload", *SAFETY}
WARN = {"stale", "failsafe", "vehicle_back", "stall", "abort", "hold_failed", "climb_timeout", "command_rejected",
        "vehicle_reboot", "internal_error", "autopilot_refused", "safe_stop_timeout", "vehicle_clock_slow", "overload",
        *SAFETY}


class EventLog:
    """Fan-out of flight events; ``mission_t`` and ``flight_t`` are read at emit time."""

    def __init__(self, *, mission_t: Callable[[], float], flight_t: Callable[[], float],
                 status: StatusView, observer: Observer | None = None,
                 on_sink_error: Callable[[str, BaseException], None] | None = None) -> None:
        self._mission_t = mission_t
        self._flight_t = flight_t
        self.status = status
        self.observer = observer
        self.record: RecordWriter | None = None
        self._on_sink_error = on_sink_error
        self.observer_errors = 0
        self.last_observer_error: str | None = None

    def emit(self, kind: str, *, t: float | None = None, **data: Any) -> dict[str, Any]:
        t = self._mission_t() if t is None else t
        event = {"t": round(float(t), 4), "kind": kind, "flight_t": round(self._flight_t(), 3), **data}
        if self.record is not None and not self.record.closed:
            try:
                self.record.event(t, kind, **{k: v for k, v in event.items() if k not in ("t", "kind")})
            except Exception as err:  # noqa: BLE001 - the record is lost: that is the flight's failure
                self.record = None
                self._sink_failed("record", err)
        self.notify(event)
        if kind in LOUD:
            detail = " ".join(f"{k}={v}" for k, v in data.items())
            try:
                self.status.log(f"[{self._flight_t():7.1f}s] {kind} {detail}".rstrip(), warning=kind in WARN)
            except Exception as err:  # noqa: BLE001 - see _sink_failed
                self._sink_failed("status", err)
        return event

    def _sink_failed(self, sink: str, err: Exception) -> None:
        """The record and the status line are part of the flight, not optional watchers:
        their failure goes to the supervisor (safe stop), or up if there is none."""
        if self._on_sink_error is None:
            raise err
        self._on_sink_error(sink, err)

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
