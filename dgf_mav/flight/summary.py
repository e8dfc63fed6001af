"""The end of a flight: metrics.json from every part's figures, the record closed, links closed.

Why a failed write is raised and not swallowed: a flight whose record is lost is a flight
nobody can analyse, and the operator must learn it at once, not when opening an empty folder.
The metrics still reach the caller (``Flight.result``) and the observers.
"""
from __future__ import annotations

import contextlib
from typing import TYPE_CHECKING, Any

from dgf_mav.analysis.settle import crash_record_events
from dgf_mav.record import write_json
from dgf_mav.flight.predictor import predictor_summary

if TYPE_CHECKING:
    from dgf_mav.flight.flight import Flight

__all__ = ["finish"]


def finish(f: "Flight", wall_time: float) -> dict[str, Any]:
    link = f.fleet.link_summary(tlog_frames=f.tlog.frames if f.tlog else 0)
    sup = f.supervisor
    extra = dict(mission=f.mission.name, algo=getattr(f.controller, "algo", type(f.controller).__name__),
                 predictor=predictor_summary(f.predictor), time_scale=f.opt.time_scale, dt=f.mission.control.dt,
                 wall_time_s=round(wall_time, 3), loop={**f.stats.summary(),
                                                        "worst_gap_ms": round(f.stall.worst_gap_s * 1e3, 3)},
                 link=link, excluded=f.roster.summary(), aborted=f.abort_reason, error=f.error,
                 internal_error=({"task": sup.failure.task, "error": f"{type(sup.failure.error).__name__}: "
                                  f"{sup.failure.error}"[:500], "later_failures": sup.later_failures}
                                 if sup.failure is not None else None),
                 rejected_commands=f.rejected_commands, observer_errors=f.events.observer_errors,
                 last_observer_error=f.events.last_observer_error, phase_reached=f.phase,
                 backstops=f.backstops,
                 safety=dict(f.envelope.counts) if f.envelope is not None else {})
    result = f.truth_scorer.apply(f.metrics.result(**extra))  # success on truth where there is one
    if f.abort_reason is not None or f.error is not None:
        result["success"] = False
    try:
        if f.record is not None:
            f.events.record = None
            for kind, data in crash_record_events(f.metrics):
                f.record.event(data.pop("t"), kind, **data)
            f.record.close(result)
        f.truth_scorer.close()
        if f.tlog is not None:
            f.tlog.close()
    except Exception as err:  # noqa: BLE001 - reported as the flight's failure, after the links are closed
        f.fleet.close()
        sup.fail("record", err)
        with contextlib.suppress(Exception):
            f.record.close()
        if f.out_dir is not None and not (f.out_dir / "metrics.json").is_file():
            with contextlib.suppress(OSError):  # the samples failed, not the disk: keep the verdict
                write_json(f.out_dir / "metrics.json", {**result, "error": f.error})
        result["error"] = f.error
        return result
    f.fleet.close()
    return result
