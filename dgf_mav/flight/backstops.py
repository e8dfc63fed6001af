"""Vehicle-side backstops: before arming, read the failsafe parameters that protect the swarm
when this controller cannot (it died, the link died, the process was suspended) and refuse to
fly a vehicle whose failsafe would endanger the others.

The rule, per parameter (``RULES``): a value is

* ``refuse`` — the vehicle's own reaction to losing us would drop it out of the sky inside the
  swarm (terminate, disarm) or leave it flying blind for longer than ``MAX_BLIND_S`` (at the
  mission's 5 m/s that is 25 m of someone else's airspace): the flight ends before arming
  (exit 3, message naming vehicle, parameter, value and what to set);
* ``warn`` — legal but worth knowing (Return-to-launch through a wall, a speed limit below
  the mission's, a fence that is uploaded but not acted on): an event ``param_unsafe`` and the finding in
  metrics.json ``backstops``; the flight goes on;
* otherwise fine. A parameter the autopilot does not answer for is reported as unread.

Only the value as the autopilot holds it counts: we never set parameters (changing a vehicle's
failsafe behind its operator's back is worse than refusing to fly it).
"""
from __future__ import annotations

import asyncio
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from dgf_mav.errors import LinkError
from dgf_mav.flight.safety import mission_fence
from dgf_mav.link.fence import fence_result_name, upload_fence
from dgf_mav.link.params import ParamReader

if TYPE_CHECKING:
    from dgf_mav.flight.flight import Flight

__all__ = ["FENCE_MARGIN_M", "MAX_BLIND_S", "RULES", "audit", "judge", "vehicle_fence"]

MAX_BLIND_S = 5.0
FENCE_MARGIN_M = 5.0  # the autopilot's fence lies this far outside ours: our envelope acts first


@dataclass(frozen=True)
class Rule:
    name: str
    check: Callable[[float, Any], tuple[str, str] | None]  # (value, mission) -> (verdict, why) or None


def _timeout(param: str) -> Rule:
    def check(v: float, m: Any) -> tuple[str, str] | None:
        if v <= 0 or v > MAX_BLIND_S:
            return "refuse", f"flies blind for {v:g} s after losing setpoints (set 0 < {param} <= {MAX_BLIND_S:g})"
        return None
    return Rule(param, check)


def _actions(param: str, refuse: dict[int, str], warn: dict[int, str]) -> Rule:
    def check(v: float, m: Any) -> tuple[str, str] | None:
        k = int(v)
        if k in refuse:
            return "refuse", f"{param}={k} ({refuse[k]}) would drop the vehicle inside the swarm"
        if k in warn:
            return "warn", f"{param}={k} ({warn[k]})"
        return None
    return Rule(param, check)


def _speed(param: str, scale: float) -> Rule:
    def check(v: float, m: Any) -> tuple[str, str] | None:
        limit = v / scale
        if limit < m.control.max_speed:
            return "warn", f"{param} caps the vehicle at {limit:g} m/s, below the mission's {m.control.max_speed:g}"
        return None
    return Rule(param, check)


RULES: dict[str, list[Rule]] = {
    "px4": [
        _timeout("COM_OF_LOSS_T"),
        _actions("COM_OBL_RC_ACT", {6: "terminate", 7: "disarm"},
                 {3: "Return: flies home through the wall", 2: "Manual with no pilot"}),
        _actions("NAV_DLL_ACT", {5: "terminate", 6: "disarm"},
                 {2: "Return: flies home through the wall"}),  # 0 is fine: COM_OF_LOSS_T acts first
        _speed("MPC_XY_VEL_MAX", 1.0),
        _actions("GF_ACTION", {5: "terminate"}, {0: "the uploaded fence is not acted on"}),
    ],
    "ardupilot": [
        _timeout("GUID_TIMEOUT"),
        _actions("FS_GCS_ENABLE", {}, {1: "RTL: flies home through the wall",  # 0: GUID_TIMEOUT stops it
                                       3: "SmartRTL: flies back through the swarm",
                                       4: "SmartRTL: flies back through the swarm"}),
        _speed("WPNAV_SPEED", 100.0),
        _actions("FENCE_ENABLE", {}, {0: "the uploaded fence is not acted on"}),
    ],
}


def judge(dialect: str, values: dict[str, float | int | None], mission: Any) -> list[dict[str, Any]]:
    """Findings for one vehicle: ``{"param", "value", "verdict": refuse|warn|unread, "why"}``."""
    out = []
    for rule in RULES.get(dialect, []):
        v = values.get(rule.name)
        if v is None:
            out.append({"param": rule.name, "value": None, "verdict": "unread", "why": "not answered"})
            continue
        found = rule.check(float(v), mission)
        if found is not None:
            out.append({"param": rule.name, "value": v, "verdict": found[0], "why": found[1]})
    return out


def vehicle_fence(f: "Flight") -> list[tuple[float, float]]:
    """The mission's fence (as the envelope will use it), pushed ``FENCE_MARGIN_M`` outward from
    its centroid, as (lat, lon) degrees."""
    m = f.mission
    start = f.table.snapshot().ned[:, :2] if m.safety.geofence is None else None
    poly = mission_fence(m, extra_points=start)
    c = poly.mean(axis=0)
    d = poly - c
    poly = poly + d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9) * FENCE_MARGIN_M
    points = [f.frame.geodetic_of(np.array([n, e, 0.0])) for n, e in poly]
    return [(p.lat, p.lon) for p in points]


async def _fence(f: "Flight", s: Any, polygon: list[tuple[float, float]]) -> str:
    try:
        result = await upload_fence(s, polygon)
    except LinkError as err:
        return f"no answer: {err}"
    return fence_result_name(result)


async def audit(f: "Flight") -> None:
    """Read, judge and report every vehicle's backstops, upload the fence; raise
    :class:`LinkError` on a refusal."""
    async def one(s: Any) -> tuple[Any, dict[str, Any]]:
        name = s.dialect.name if s.dialect is not None else ""
        reader = ParamReader(s, bytewise=name == "px4")
        return s, await reader.read([r.name for r in RULES.get(name, [])])

    results = await asyncio.gather(*(one(s) for s in f.sessions))
    report: dict[str, Any] = {"vehicles": [], "refused": [], "warnings": 0, "unread": 0}
    for s, values in results:
        findings = judge(s.dialect.name if s.dialect else "", values, f.mission)
        report["vehicles"].append({"uav": s.index, "params": values, "findings": findings})
        for x in findings:
            if x["verdict"] == "unread":
                report["unread"] += 1
                continue
            f.event("param_unsafe", uav=s.index, **x)
            if x["verdict"] == "refuse":
                report["refused"].append(f"vehicle {s.index} ({s.endpoint}): {x['why']}")
            else:
                report["warnings"] += 1
    timeouts = [float(v["params"][k]) for v in report["vehicles"] for k in ("COM_OF_LOSS_T", "GUID_TIMEOUT")
                if v["params"].get(k) is not None and float(v["params"][k]) > 0]
    if f.opt.stall_limit_s is None and timeouts:  # a stall is when the first vehicle would fail safe
        f.stall.limit = min(timeouts) / f.clock.scale
    report["stall_limit_s"] = round(f.stall.limit * f.clock.scale, 3)
    polygon = vehicle_fence(f)
    fences = await asyncio.gather(*(_fence(f, s, polygon) for s in f.sessions))
    report["fence"] = {"vertices": len(polygon), "margin_m": FENCE_MARGIN_M, "results": list(fences),
                       "accepted": sum(r == "MAV_MISSION_ACCEPTED" for r in fences)}
    for s, r in zip(f.sessions, fences):
        if r != "MAV_MISSION_ACCEPTED":
            f.event("fence_rejected", uav=s.index, result=r)
    f.backstops = report
    if report["refused"]:
        more = f" (and {len(report['refused']) - 1} more)" if len(report["refused"]) > 1 else ""
        raise LinkError(f"unsafe failsafe parameters, not arming: {report['refused'][0]}{more}")
