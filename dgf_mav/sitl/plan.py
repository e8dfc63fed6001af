"""Which autopilot each vehicle runs, from which build, booting where: flags, environment, mission.

Folders come from ``--px4 DIR`` / ``--ardupilot DIR``; a flag without DIR, or no flag at
all, takes ``DGF_PX4_SITL`` / ``DGF_ARDUPILOT_SITL``. With no ``--autopilot`` list the one
autopilot given is flown, and flags win over the environment, so ``fly --px4 DIR`` on a
machine (or CI) that sets both variables flies PX4 rather than refusing as ambiguous.
"""
from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from dgf_mav.errors import InputError
from dgf_mav.sitl.builds import AUTOPILOTS, ENV_VARS, Build, find_build
from dgf_mav.sitl.instance import Home

__all__ = ["SwarmPlan", "cpu_warning", "homes_for", "parse_autopilots", "plan_swarm", "sitl_requested"]

# Cores one instance takes at 1x, measured here with nothing connected (PX4 SIH's lockstep loop,
# ArduCopter's own physics). Both scale with the speed-up. On 2 cores, 8 PX4 at 2x (~1.8 cores)
# left fly's telemetry seconds old and the flight failed; 4 PX4 + 4 ArduCopter at 2x (~1.3) and
# 8 ArduCopter at 2x (~0.8) flew clean; 8 ArduCopter at 4x (~1.6) overran half the loop's periods.
CORES_PER_INSTANCE = {"px4": 0.11, "ardupilot": 0.05}
CPU_WARN_FRACTION = 0.7


@dataclass(frozen=True)
class SwarmPlan:
    autopilots: list[str]
    builds: dict[str, Build]
    homes: list[Home]
    speedup: float


def sitl_requested(px4: str | None, ardupilot: str | None, autopilot: str | None) -> bool:
    """Whether ``fly`` was asked for SITL: a flag (with or without DIR) or an autopilot list.
    The environment variables alone never start a swarm in ``fly``: they only say where."""
    return px4 is not None or ardupilot is not None or bool(autopilot)


def plan_swarm(mission: Any, *, px4: str | None, ardupilot: str | None, autopilot: str | None,
               count: int | None, speedup: float = 1.0,
               environ: Mapping[str, str] | None = None) -> SwarmPlan:
    env = os.environ if environ is None else environ
    flags = {"px4": px4, "ardupilot": ardupilot}  # None: not given; "": given without DIR
    folders = {ap: flags[ap] or env.get(ENV_VARS[ap]) or None for ap in AUTOPILOTS}
    for ap in AUTOPILOTS:
        if flags[ap] == "" and not folders[ap]:
            raise InputError(f"--{ap} without DIR needs {ENV_VARS[ap]} set to the build folder")
    given = [ap for ap in AUTOPILOTS if flags[ap] is not None] or [ap for ap in AUTOPILOTS if folders[ap]]
    if not given:
        raise InputError("no SITL build given: use --px4 DIR and/or --ardupilot DIR "
                         "(or set DGF_PX4_SITL / DGF_ARDUPILOT_SITL)")
    available = [ap for ap in AUTOPILOTS if folders[ap]]
    autopilots = parse_autopilots(autopilot, count, given if not autopilot else available, mission.swarm.count)
    builds = {ap: find_build(ap, folders[ap]) for ap in sorted(set(autopilots))}  # type: ignore[arg-type]
    return SwarmPlan(autopilots, builds, homes_for(mission, len(autopilots)), speedup)


def cpu_warning(plan: SwarmPlan, cores: int | None = None) -> str | None:
    """A one-line warning when the swarm would leave too little CPU for ``fly`` (stale telemetry,
    then vehicles excluded), or ``None``."""
    cores = cores or os.cpu_count() or 1
    need = plan.speedup * sum(CORES_PER_INSTANCE.get(ap, 0.1) for ap in plan.autopilots)
    if need <= CPU_WARN_FRACTION * cores:
        return None
    return (f"warning: {len(plan.autopilots)} SITL instances at {plan.speedup:g}x need ~{need:.1f} of this "
            f"machine's {cores} cores; fly's telemetry will lag and vehicles may be excluded as stale "
            f"(use a lower speed-up)")


def parse_autopilots(text: str | None, count: int | None, available: list[str], default_count: int) -> list[str]:
    """The autopilot of each vehicle from ``--autopilot``: ``px4``, ``px4,ardupilot,...`` (one
    per vehicle) or ``px4:4,ardupilot:4`` (counts). With no list, the one autopilot given.
    ``count`` is ``--count`` (None: the list's length, else ``default_count``, the mission's)."""
    if not text:
        if len(available) != 1:
            raise InputError("--px4 and --ardupilot both given: say which vehicle flies which with --autopilot")
        return [available[0]] * (count or default_count)
    out: list[str] = []
    for item in text.split(","):
        name, _, k = item.strip().partition(":")
        name = name.strip().lower()
        if name not in AUTOPILOTS:
            raise InputError(f"--autopilot: unknown autopilot {name!r} (use {', '.join(AUTOPILOTS)})")
        if name not in available:
            flag = "--px4" if name == "px4" else "--ardupilot"
            raise InputError(f"--autopilot names {name} but no {name} build was given ({flag} DIR or "
                             f"{'DGF_PX4_SITL' if name == 'px4' else 'DGF_ARDUPILOT_SITL'})")
        try:
            times = int(k) if k else 1
        except ValueError:
            raise InputError(f"--autopilot: {item!r}: the count after ':' must be an integer") from None
        if times < 1:
            raise InputError(f"--autopilot: {item!r}: the count must be at least 1")
        out += [name] * times
    if len(out) == 1:
        return out * (count or default_count)
    if count is not None and len(out) != count:
        raise InputError(f"--autopilot lists {len(out)} vehicles but the swarm has {count}")
    return out


def homes_for(mission: Any, count: int) -> list[Home]:
    """Boot positions at the mission's spawn points, on the ground at the origin's altitude."""
    import pymap3d

    from dgf_mav.mission.scenario import initial_positions

    points = initial_positions(mission, count)
    o = mission.origin
    homes = []
    for north, east in points:
        lat, lon, _ = pymap3d.ned2geodetic(float(north), float(east), 0.0, o.lat, o.lon, o.alt)
        homes.append(Home(float(lat), float(lon), float(o.alt)))
    return homes
