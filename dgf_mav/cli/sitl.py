"""``dgf-mav sitl``: start a real PX4 / ArduCopter SITL swarm at a mission's spawn points.

It runs in the foreground until Ctrl-C / SIGTERM / SIGHUP, then stops every instance it
started (by process group) and exits 0. It prints the ``--connect`` URL to give
``dgf-mav fly`` once every instance heartbeats. An instance that dies, at start or later,
ends the launcher with one line naming it and quoting its log (exit 3); a build folder
without a usable binary is one line, exit 2. Killed with ``kill -9`` it leaves nothing
behind either: the instances are tied to its life by the kernel.
"""
from __future__ import annotations

import argparse
import signal
import sys
import time
from datetime import datetime, timezone
from pathlib import Path
from types import FrameType

from dgf_mav.cli.args import add_common, positive_float, positive_int

__all__ = ["add_parser", "add_sitl_source_args", "run_sitl"]


def add_sitl_source_args(p: argparse.ArgumentParser | argparse._ArgumentGroup, *, fly: bool = False) -> None:
    """``--px4``, ``--ardupilot``, ``--autopilot`` and ``--speedup``, shared with ``fly``."""
    p.add_argument("--px4", nargs="?", const="", metavar="DIR",
                   help="PX4 SITL build: the unpacked archive or a source checkout after its build "
                   "(DIR may be left out when DGF_PX4_SITL is set)")
    p.add_argument("--ardupilot", nargs="?", const="", metavar="DIR",
                   help="ArduCopter SITL build: the unpacked archive or a source checkout after its build "
                   "(DIR may be left out when DGF_ARDUPILOT_SITL is set)")
    p.add_argument("--autopilot", metavar="LIST",
                   help="autopilot per vehicle for mixed swarms: px4,ardupilot,... or px4:4,ardupilot:4")
    if not fly:  # fly starts the swarm at its own --time-scale
        p.add_argument("--speedup", type=positive_float, default=1.0, metavar="K",
                       help="simulation speed-up (ArduCopter --speedup, PX4 SIH PX4_SIM_SPEED_FACTOR; "
                            "then fly with --time-scale K). PX4 SIH costs ~11 %% of a core per "
                            "vehicle at 1x: K x N x 11 %% must leave room for fly")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sitl", help="start a real PX4/ArduCopter SITL swarm at a mission's spawn points",
        description="Start N real SITL autopilots with their homes at the mission's spawn points, wait until "
        "each heartbeats, print the --connect URL for 'dgf-mav fly', and stop them all on Ctrl-C. "
        "Build folders come from the flags or from DGF_PX4_SITL / DGF_ARDUPILOT_SITL.")
    p.add_argument("mission", help="mission YAML file (its origin and spawn place the vehicles)")
    add_sitl_source_args(p)
    p.add_argument("--count", type=positive_int, metavar="N", help="vehicles (default: the mission's swarm.count)")
    p.add_argument("--out", type=Path, help="folder for the instances' working folders and logs "
                   "(default runs/sitl-<mission>-<UTC time>/)")
    add_common(p)
    p.set_defaults(func=run_sitl)


class _Stop(Exception):
    def __init__(self, sig: int) -> None:
        super().__init__(signal.Signals(sig).name)


def _raise_stop(sig: int, frame: FrameType | None) -> None:
    raise _Stop(sig)


def run_sitl(args: argparse.Namespace) -> int:
    from dgf_mav.mission import load_mission
    from dgf_mav.sitl import SitlSwarm, plan_swarm
    from dgf_mav.sitl.plan import cpu_warning

    mission = load_mission(args.mission)
    plan = plan_swarm(mission, px4=args.px4, ardupilot=args.ardupilot, autopilot=args.autopilot,
                      count=args.count, speedup=args.speedup)
    if (warning := cpu_warning(plan)) is not None:
        print(warning, file=sys.stderr, flush=True)
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    out = args.out or Path("runs") / f"sitl-{mission.name}-{stamp}"
    swarm = SitlSwarm(plan.autopilots, plan.builds, plan.homes, out, speedup=plan.speedup)
    say = (lambda text: None) if args.quiet else (lambda text: print(text, flush=True))
    previous = {sig: signal.signal(sig, _raise_stop) for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    stopped_by: str | None = None
    try:
        try:
            kinds = ", ".join(f"{plan.autopilots.count(ap)} {ap}" for ap in sorted(set(plan.autopilots)))
            say(f"starting {swarm.count} SITL instances ({kinds}) in {out}/")
            swarm.start()
            swarm.wait_heartbeats(on_heartbeat=lambda inst, t: say(f"  {inst.label}: heartbeat after {t:.1f} s"))
            scale = f" --time-scale {plan.speedup:g}" if plan.speedup != 1.0 else ""
            print(f"ready: {swarm.count} vehicles; fly with: dgf-mav fly {args.mission} --connect {swarm.url}{scale}",
                  flush=True)
            say("Ctrl-C stops them all")
            while True:
                swarm.check()
                time.sleep(0.5)
        except _Stop as stop:
            stopped_by = str(stop)
        finally:
            for sig in previous:  # a second Ctrl-C must not cut the stop short
                signal.signal(sig, signal.SIG_IGN)
            swarm.stop()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        sys.stdout.flush()
    say(f"{stopped_by}: stopped {swarm.count} SITL instances")
    return 0
