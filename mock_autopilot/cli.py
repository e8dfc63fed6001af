"""``mock-autopilot``: run a mock PX4 (or ArduCopter) swarm until SIGINT/SIGTERM.

Thin on purpose: parse, validate into one-line errors (exit 2), start :class:`MockSwarm`,
wait for a signal, close the sockets, exit 0. A port that cannot be bound exits 3.
"""
from __future__ import annotations

import argparse
import asyncio
import contextlib
import os
import signal
import sys
from collections.abc import Sequence

from mock_autopilot.autopilot import BootTiming
from mock_autopilot.errors import BadInput, MockError
from mock_autopilot.estimate import parse_estimate_error
from mock_autopilot.firmware import firmwares_for
from mock_autopilot.response import responses_for
from mock_autopilot.spawn import from_mission, load_positions
from mock_autopilot.swarm import MockSwarm
from mock_autopilot.wire import Signing

__all__ = ["PROG", "build_parser", "main"]

PROG = "mock-autopilot"
InputError = BadInput


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        raise InputError(message)


def _origin(text: str) -> tuple[float, float, float]:
    try:
        lat, lon, alt = (float(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--origin must be LAT,LON,ALT, got {text!r}") from None
    if not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise argparse.ArgumentTypeError(f"--origin latitude/longitude out of range: {text!r}")
    return lat, lon, alt


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog=PROG, description="Mock PX4 or ArduCopter multicopter swarm on MAVLink 2 over UDP (SITL ports).")
    p.add_argument("--autopilot", default="px4", metavar="NAME[,NAME...]",
                   help="firmware to impersonate: px4 (default) or ardupilot; a comma list of one per "
                   "vehicle mixes them")
    p.add_argument("--profile", metavar="PROFILE[,PROFILE...]",
                   help="velocity response to imitate: px4_sih, ardupilot_copter, ideal or a profile YAML "
                   "(dgf-mav identify writes them); a comma list gives one per vehicle; default: each "
                   "firmware's identified profile")
    p.add_argument("--boot-delay", type=float, metavar="S",
                   help="simulated seconds from power-on until arming (PX4) or GUIDED and arming "
                   "(ArduCopter) are possible; default 4.6 (PX4) / 10 (ArduCopter; real SITL ~44)")
    p.add_argument("--count", type=int, help="number of vehicles (default: the mission's swarm.count, else 1)")
    p.add_argument("--base-port", type=int, default=14540, help="vehicle i sends to 127.0.0.1:BASE+i")
    p.add_argument("--local-port-base", type=int, default=14580, help="vehicle i binds LOCAL+i (PX4: 14580)")
    p.add_argument("--positions", metavar="FILE", help="spawn points: a JSON or YAML list of [north, east] "
                   "metres in the mission frame, one per vehicle (with --origin)")
    p.add_argument("--spawn", metavar="MISSION", help="place vehicles at a dgf-mav mission's spawn points "
                   "(needs dgf-mav installed; --positions needs nothing)")
    p.add_argument("--origin", type=_origin, help="LAT,LON,ALT of the mission frame origin")
    p.add_argument("--gcs-port", type=int, default=14550, metavar="PORT",
                   help="each vehicle also streams to a ground station on GCS-HOST:PORT, as PX4 SITL "
                        "(default 14550)")
    p.add_argument("--gcs-host", default="127.0.0.1", help="ground station host (default 127.0.0.1)")
    p.add_argument("--gcs-local-port-base", type=int, default=18570, metavar="PORT",
                   help="vehicle i's GCS link binds PORT+i (PX4: 18570); 0 picks free ports")
    p.add_argument("--no-gcs", action="store_true", help="no ground-station link")
    p.add_argument("--time-scale", type=float, default=1.0, help="simulated seconds per wall second")
    p.add_argument("--loss", type=float, default=0.0, help="drop probability per datagram, both ways")
    p.add_argument("--delay", type=float, default=0.0, metavar="MS", help="added latency per datagram")
    p.add_argument("--jitter", type=float, default=0.0, metavar="MS", help="uniform +- jitter (reorders)")
    p.add_argument("--duplicate", type=float, default=0.0, metavar="P",
                   help="probability of sending a datagram twice, both ways")
    p.add_argument("--sysids", metavar="LIST", help="comma-separated system ids, one per vehicle "
                   "(default 1..N as PX4 SITL; repeat one to test sysid collisions)")
    p.add_argument("--watch-parent", type=int, metavar="PID",
                   help="exit when process PID is gone (the embedded mock must not outlive `dgf-mav fly`)")
    p.add_argument("--signing-key", metavar="HEX", default=os.environ.get("MOCK_AUTOPILOT_SIGNING_KEY"),
                   help="32-byte MAVLink 2 signing key, 64 hex digits (or set MOCK_AUTOPILOT_SIGNING_KEY, "
                        "which keeps the key out of the process list)")
    p.add_argument("--seed", type=int, help="seed for loss/jitter and GPS noise")
    p.add_argument("--gps-noise", type=float, default=0.0, metavar="M", help="GPS-like wander, metres")
    p.add_argument("--estimate-error", default="none", metavar="MODEL",
                   help="estimator error the vehicles fly on: px4_sih (as measured on PX4 SIH), none (default), "
                        "or POS_M,VEL_MS[,CORRELATION_S[,REPORT_BIAS_MS]]; the truth then streams as "
                        "HIL_STATE_QUATERNION")
    p.add_argument("--lean", action="store_true", help="stream only HEARTBEAT, LOCAL_POSITION_NED and "
                   "GLOBAL_POSITION_INT (50 Hz): for big swarms")
    p.add_argument("--partner", choices=("first", "last"), default="first",
                   help="reply to the first sender (PX4) or follow the last one")
    return p


def _placement(args: argparse.Namespace) -> tuple[object, tuple[float, float, float] | None, int]:
    """Spawn points, origin and count from --positions or --spawn (and --count, --origin)."""
    if args.positions and args.spawn:
        raise InputError("give --positions FILE or --spawn MISSION, not both")
    if args.positions:
        spawn = load_positions(args.positions)
        count = args.count if args.count is not None else len(spawn)
        if len(spawn) != count:
            raise InputError(f"--positions {args.positions}: {len(spawn)} positions for {count} vehicles")
        return spawn, args.origin, count
    if args.spawn:
        spawn, origin, count = from_mission(args.spawn, args.count)
        return spawn, args.origin or origin, count
    return None, args.origin, args.count if args.count is not None else 1


def _swarm_from_args(args: argparse.Namespace) -> MockSwarm:
    if args.count is not None and args.count < 1:
        raise InputError(f"--count must be at least 1, got {args.count}")
    spawn, origin, count = _placement(args)
    if count < 1:
        raise InputError(f"--count must be at least 1, got {count}")
    if not args.time_scale > 0:
        raise InputError(f"--time-scale must be positive, got {args.time_scale}")
    if not 0.0 <= args.loss <= 1.0:
        raise InputError(f"--loss must be in [0, 1], got {args.loss}")
    if args.delay < 0 or args.jitter < 0:
        raise InputError("--delay and --jitter must not be negative")
    if not 0.0 <= args.duplicate <= 1.0:
        raise InputError(f"--duplicate must be in [0, 1], got {args.duplicate}")
    sysids = None
    if args.sysids:
        try:
            sysids = [int(part) for part in args.sysids.split(",")]
        except ValueError:
            raise InputError(f"--sysids must be comma-separated integers, got {args.sysids!r}") from None
        if len(sysids) != count or not all(1 <= s <= 255 for s in sysids):
            raise InputError(f"--sysids needs {count} ids in 1-255, got {args.sysids!r}")
    for name, base in (("--base-port", args.base_port), ("--local-port-base", args.local_port_base)):
        if not (1 <= base and base + count - 1 <= 65535):
            raise InputError(f"{name} {base} leaves no room for {count} vehicles")
    if not args.no_gcs:
        if not 1 <= args.gcs_port <= 65535:
            raise InputError(f"--gcs-port must be in 1-65535, got {args.gcs_port}")
        base = args.gcs_local_port_base
        if base and not (1 <= base and base + count - 1 <= 65535):
            raise InputError(f"--gcs-local-port-base {base} leaves no room for {count} vehicles")
    names = [part.strip().lower() for part in args.autopilot.split(",")]
    autopilot = names[0] if len(names) == 1 else names
    try:
        firmwares = firmwares_for(autopilot, count)
    except ValueError as err:
        raise InputError(f"--autopilot: {err}") from None
    responses = None
    if args.profile:
        parts = [part.strip() for part in args.profile.split(",")]
        responses = parts[0] if len(parts) == 1 else parts
        try:
            responses_for(responses, [fw.name for fw in firmwares])
        except ValueError as err:
            raise InputError(f"--profile: {err}") from None
    boot = None
    if args.boot_delay is not None:
        if not 0 <= args.boot_delay <= 3600:
            raise InputError(f"--boot-delay must be in [0, 3600] s, got {args.boot_delay}")
        # One timing for all: the firmware's telemetry/heartbeat delays, this readiness delay.
        base = firmwares[0].boot
        boot = BootTiming(telemetry=min(base.telemetry, args.boot_delay), heartbeat=min(base.heartbeat, args.boot_delay),
                          ready=args.boot_delay)
    try:
        signing = Signing.from_hex(args.signing_key)
    except ValueError as err:
        raise InputError(f"--signing-key: {err}") from None
    try:
        estimate_error = parse_estimate_error(args.estimate_error)
    except ValueError as err:
        raise InputError(f"--estimate-error: {err}") from None
    return MockSwarm(
        count=count,
        base_port=args.base_port,
        local_port_base=args.local_port_base,
        spawn=spawn,
        origin=origin,
        time_scale=args.time_scale,
        loss=args.loss,
        delay_ms=args.delay,
        jitter_ms=args.jitter,
        duplicate=args.duplicate,
        sysids=sysids,
        signing=signing,
        seed=args.seed,
        profile="lean" if args.lean else "full",
        gps_noise=args.gps_noise,
        estimate_error=estimate_error,
        partner=args.partner,
        autopilot=autopilot,
        boot=boot,
        gcs_port=None if args.no_gcs else args.gcs_port,
        gcs_host=args.gcs_host,
        gcs_local_port_base=args.gcs_local_port_base,
        responses=responses,
    )


async def _watch_parent(pid: int, stop: asyncio.Event) -> None:
    """Set ``stop`` once ``pid`` has died (SIGKILL leaves no chance to tell us otherwise).

    Polls: when the parent dies we are re-parented, so ``getppid`` changes; ``kill(pid, 0)``
    covers a watcher that is not our parent.
    """
    parent_at_start = os.getppid()
    while not stop.is_set():
        gone = os.getppid() != parent_at_start if parent_at_start == pid else not _alive(pid)
        if gone:
            print(f"{PROG}: process {pid} is gone: stopping", flush=True)
            stop.set()
            return
        await asyncio.sleep(0.25)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


async def _serve(swarm: MockSwarm, watch_parent: int | None = None) -> None:
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    watcher = asyncio.create_task(_watch_parent(watch_parent, stop)) if watch_parent else None
    async with swarm:
        n = swarm.count
        print(
            f"{PROG}: {n} vehicle(s), sysid 1-{n}, UDP {swarm.host}:{swarm.local_port_base}-"
            f"{swarm.local_port_base + n - 1} -> {swarm.remote_host}:{swarm.base_port}-"
            f"{swarm.base_port + n - 1}, time scale {swarm.time_scale:g}, "
            f"autopilot {'/'.join(sorted({fw.name for fw in swarm.firmwares}))}"
            + (f", GCS link -> {swarm.gcs_host}:{swarm.gcs_port}" if swarm.gcs_port is not None else "")
            + (f" ({swarm.gcs.fallbacks} GCS port(s) taken: free ones used)" if swarm.gcs and swarm.gcs.fallbacks else ""),
            flush=True,
        )
        await stop.wait()
    if watcher is not None:
        watcher.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await watcher
    print(f"{PROG}: stopped", flush=True)


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        swarm = _swarm_from_args(args)
        asyncio.run(_serve(swarm, args.watch_parent))
    except MockError as err:
        print(f"{PROG}: error: {err}", file=sys.stderr)
        return err.exit_code
    except ValueError as err:
        print(f"{PROG}: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
