"""``dgf-mav fly``: argument parsing and wiring for :class:`dgf_mav.flight.flight.Flight`.

Where the vehicles come from, first match wins: ``--connect`` URLs, ``--px4`` /
``--ardupilot`` / ``--autopilot`` (a real SITL swarm started for this flight, as ``dgf-mav
sitl`` would, and stopped after it), the mission's ``vehicles:`` list, else the embedded mock
swarm (a child process on free ports). Signals:
the first SIGINT/SIGTERM is a safe stop (Hold, at rest, record written); a second SIGINT
exits at once, closing the record best-effort. Exit codes are mapped by :mod:`dgf_mav.cli`.
"""
from __future__ import annotations

import argparse
import asyncio
import contextlib
import importlib.util
import os
import signal
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from dgf_mav.cli.args import add_common, default_out_dir, fraction, positive_float, positive_int
from dgf_mav.cli.view import FanOut, add_view_flags, attach_view, live_view, view_access
from dgf_mav.errors import InputError, LinkError
from dgf_mav.link.urls import Endpoint, parse_urls, share

if TYPE_CHECKING:  # imported where a flight starts: `dgf-mav --help` and bad arguments stay quick
    from dgf_mav.flight.flight import Flight, FlightOptions


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "fly", help="fly a mission over MAVLink (PX4/ArduPilot, SITL, or the bundled mock)",
        description="Fly a mission over MAVLink. With no --connect and no vehicles: in the mission, "
        "the bundled mock swarm is started and flown over real UDP.")
    p.add_argument("mission", help="mission YAML file")
    p.add_argument("--connect", action="append", metavar="URL", default=[],
                   help="vehicle link(s): udpin://0.0.0.0:14540-14547, udp://:14540, udpout://HOST:PORT, "
                   "tcp://HOST:PORT, serial://DEVICE:BAUD; may repeat; one vehicle per endpoint, or several "
                   "on one link (radio, mavlink-router): URL?count=N, URL?sysid=1-4, or one URL with --n N")
    p.add_argument("--sitl", action="store_true",
                   help="shortcut for PX4 SITL multi-vehicle: udpin://0.0.0.0:14540+i for i < N")
    p.add_argument("--n", type=positive_int, help="override swarm.count")
    p.add_argument("--time-scale", type=positive_float, default=1.0, metavar="K",
                   help="mission seconds per wall second (the vehicles must run at the same K)")
    p.add_argument("--mqtt", metavar="URL", help="publish state/events and take operator commands (mqtt://...)")
    p.add_argument("--out", type=Path, help="record directory (default runs/<mission>-<UTC time>/)")
    p.add_argument("--signing-key", metavar="HEX", default=os.environ.get("DGF_MAV_SIGNING_KEY"),
                   help="MAVLink 2 signing key, 64 hex digits (or set DGF_MAV_SIGNING_KEY, which "
                        "keeps the key out of the process list)")
    p.add_argument("--land", action="store_true", help="land and disarm after the mission")
    p.add_argument("--ready-timeout", type=positive_float, default=30.0, metavar="S",
                   help="seconds to wait for every vehicle to be ready (default 30)")
    p.add_argument("--sysid", type=int, default=255, help="our MAVLink system id (default 255)")
    p.add_argument("--telemetry-hz", type=positive_float, default=50.0,
                   help="LOCAL_POSITION_NED rate to request (default 50)")
    p.add_argument("--predictor", choices=("model", "lag", "cv", "none"), default="model",
                   help="state predictor: model (the identified response of each vehicle's autopilot, "
                   "default), lag (first-order 0.2 s), cv (constant velocity), none")
    p.add_argument("--no-predict", action="store_true", help=argparse.SUPPRESS)  # debug: show the failure
    sitl = p.add_argument_group("real SITL swarm started for the flight (like dgf-mav sitl; ArduCopter runs at "
                                "--time-scale)")
    from dgf_mav.cli.sitl import add_sitl_source_args

    add_sitl_source_args(sitl, fly=True)
    add_view_flags(p)
    gcs = p.add_argument_group("ground station alongside")
    gcs.add_argument("--forward", metavar="URL", help="mirror every vehicle's MAVLink to a ground station, one UDP "
                     "link per vehicle (e.g. udpout://127.0.0.1:14550 for QGroundControl); read only")
    gcs.add_argument("--forward-writable", action="store_true",
                     help="also pass what the ground station sends on to the vehicles (a second commander!)")
    mock = p.add_argument_group("embedded mock swarm (only without --connect)")
    mock.add_argument("--mock-loss", type=fraction, default=0.0, metavar="P", help="datagram loss, both ways")
    mock.add_argument("--mock-profile", metavar="PROFILE[,PROFILE...]",
                      help="velocity response the mock imitates: px4_sih, ardupilot_copter, ideal (first-order "
                      "0.2 s) or a profile YAML; default: each personality's identified profile")
    mock.add_argument("--mock-estimate-error", metavar="MODEL",
                      help="the mock's vehicles fly on an erring estimate and stream their truth: px4_sih (as "
                      "measured on PX4 SIH: 0.2 m, 0.25 m/s, 2.5 s, report bias 0.2 m/s) or "
                      "POS_M,VEL_MS[,CORRELATION_S[,REPORT_BIAS_MS]]; default none")
    mock.add_argument("--mock-delay", type=float, default=0.0, metavar="MS",
                      help="added network delay each way, mission milliseconds (divided by --time-scale on the wire)")
    add_common(p)
    p.set_defaults(func=run_fly)


def _mock_args(args: argparse.Namespace) -> tuple[str, ...]:
    extra: list[str] = []
    if args.mock_profile:
        extra += ["--profile", args.mock_profile]
    if args.mock_estimate_error:
        extra += ["--estimate-error", args.mock_estimate_error]
    return tuple(extra)


def resolve_endpoints(args: argparse.Namespace, mission: Any, count: int) -> list[Endpoint] | None:
    """The vehicles' endpoints, or ``None`` for an embedded swarm (SITL or mock)."""
    from dgf_mav.sitl.plan import sitl_requested

    if sitl_requested(args.px4, args.ardupilot, args.autopilot):
        if args.connect or args.sitl:
            raise InputError("--px4/--ardupilot/--autopilot start their own swarm: leave out --connect/--sitl")
        return None
    if args.connect:
        endpoints = parse_urls(args.connect)
        if args.n is not None and args.n > 1 and len(endpoints) == 1 and endpoints[0].slot is None:
            endpoints = share(endpoints[0], count=args.n)  # one link carrying N vehicles
    elif args.sitl:
        endpoints = [Endpoint("udpin", "0.0.0.0", 14540 + i) for i in range(count)]
    elif mission.vehicles:
        endpoints = parse_urls(list(mission.vehicles))
    else:
        return None
    if args.n is not None and len(endpoints) != args.n:
        raise InputError(f"--n {args.n} but {len(endpoints)} vehicle endpoint(s) given")
    return endpoints


def run_fly(args: argparse.Namespace) -> int:
    from dgf_mav.flight.flight import FlightOptions
    from dgf_mav.link.codec import SigningConfig
    from dgf_mav.mission import load_mission

    mission = load_mission(args.mission)
    if args.n is not None:
        mission = mission.with_overrides(**{"swarm.count": args.n})
    try:
        signing = SigningConfig.from_hex(args.signing_key)
    except ValueError as err:
        raise InputError(f"--signing-key: {err}") from None
    if not 1 <= args.sysid <= 255:
        raise InputError(f"--sysid must be 1-255, got {args.sysid}")
    if args.mock_delay < 0:
        raise InputError("--mock-delay must not be negative")
    if args.mock_estimate_error:
        from mock_autopilot.estimate import parse_estimate_error

        try:
            parse_estimate_error(args.mock_estimate_error)
        except ValueError as err:
            raise InputError(f"--mock-estimate-error: {err}") from None
    mqtt_cls = _mqtt_bridge_class() if args.mqtt else None
    if mqtt_cls is not None:
        try:  # validate the URL before anything flies
            mqtt_cls(args.mqtt, mission.name)
        except ValueError as err:
            raise InputError(f"--mqtt: {err}") from None
    endpoints = resolve_endpoints(args, mission, mission.swarm.count)
    args.view_access = view_access(args)  # bad view or forward flags: exit 2 before anything flies
    if args.forward_writable and not args.forward:
        raise InputError("--forward-writable needs --forward")
    if args.forward:
        from dgf_mav.flight.forward import parse_forward_url

        parse_forward_url(args.forward)

    out = args.out or default_out_dir(mission.name)
    options = FlightOptions(
        time_scale=args.time_scale, predictor="none" if args.no_predict else args.predictor, sysid=args.sysid,
        signing=signing, ready_timeout_s=args.ready_timeout, land=args.land, position_hz=args.telemetry_hz)
    sitl_plan = None
    if endpoints is None:
        from dgf_mav.sitl.plan import cpu_warning, plan_swarm, sitl_requested

        if sitl_requested(args.px4, args.ardupilot, args.autopilot):
            sitl_plan = plan_swarm(mission, px4=args.px4, ardupilot=args.ardupilot, autopilot=args.autopilot,
                                   count=args.n, speedup=args.time_scale)
            if (warning := cpu_warning(sitl_plan)) is not None:
                print(warning, file=sys.stderr, flush=True)
            if len(sitl_plan.autopilots) != mission.swarm.count:
                mission = mission.with_overrides(**{"swarm.count": len(sitl_plan.autopilots)})
    metrics = asyncio.run(_fly(args, mission, endpoints, options, out, mqtt_cls, sitl_plan))
    from dgf_mav.cli.console import summary_lines

    for line in summary_lines(metrics):
        print(line)
    truth = metrics.get("truth")
    if truth:  # a SITL flight: what the simulator says happened, and what success was judged on
        print(f"  simulator truth: {truth['passed']}/{metrics['n']} through, min pair distance "
              f"{truth['min_pair_distance_m']} m, collisions {truth['collisions']}, wall crashes "
              f"{truth['wall_crashes']}, top speed {truth['max_speed_ms']} m/s"
              f" (judged on {metrics.get('judged_on', 'truth')})")
    if metrics.get("excluded"):
        listed = ", ".join(f"UAV {e['uav']} ({e['reason']})" for e in metrics["excluded"])
        print(f"  excluded: {listed}")
    if metrics.get("aborted"):
        print(f"  aborted: {metrics['aborted']}")
    if metrics.get("forward"):
        f = metrics["forward"]
        print(f"  forward: {f['datagrams']} datagrams to {f['to']}; from the station {f['from_station']}, "
              f"relayed {f['relayed']}, dropped (read only) {f['dropped_readonly']}")
    print(f"  record: {out}/")
    if metrics.get("sitl_error"):
        raise LinkError(metrics["sitl_error"])
    if metrics.get("error"):
        raise LinkError(metrics["error"])
    return 0 if metrics.get("success") else 1


def _mqtt_bridge_class() -> Any:
    if importlib.util.find_spec("dgf_mav.mqtt") is None:
        raise InputError("--mqtt: MQTT support (dgf_mav.mqtt) is not installed")
    module = importlib.import_module("dgf_mav.mqtt")
    return getattr(module, "MqttBridge")


class _BridgeObserver:
    """Adapts the flight's observer hooks to the bridge's publish calls."""

    def __init__(self, bridge: Any) -> None:
        self.bridge = bridge

    def on_state(self, snapshot: dict[str, Any]) -> None:
        self.bridge.publish_state(snapshot)

    def on_event(self, event: dict[str, Any]) -> None:
        self.bridge.publish_event(event)


async def _fly(args: argparse.Namespace, mission: Any, endpoints: list[Endpoint] | None, options: FlightOptions,
               out: Path, mqtt_cls: Any, sitl_plan: Any = None) -> dict[str, Any]:
    from dgf_mav.flight.embedded import EmbeddedSwarm
    from dgf_mav.flight.flight import Flight
    from dgf_mav.flight.status import StatusView

    status = StatusView(quiet=args.quiet)
    sitl = swarm = None
    async with contextlib.AsyncExitStack() as stack:
        hub = await stack.enter_async_context(live_view(args.view_access, mission))
        if sitl_plan is not None:
            from dgf_mav.sitl.embedded import EmbeddedSitl

            sitl = await stack.enter_async_context(EmbeddedSitl(sitl_plan, out / "sitl", log=status.log))
            endpoints = sitl.endpoints
        elif endpoints is None:
            swarm = await stack.enter_async_context(EmbeddedSwarm(
                Path(args.mission), mission.swarm.count, time_scale=args.time_scale, loss=args.mock_loss,
                delay_ms=args.mock_delay / args.time_scale, signing_key=args.signing_key,
                extra_args=_mock_args(args), out_dir=Path(out)))
            endpoints = swarm.endpoints
            status.log(f"embedded mock swarm: {len(endpoints)} vehicles on udp 127.0.0.1:{swarm.base_port}+i, "
                       f"time scale {args.time_scale:g}")
        bridge = None
        if mqtt_cls is not None:
            bridge = await stack.enter_async_context(mqtt_cls(args.mqtt, mission.name))
        taps, meter, forwarder = [], None, None
        if hub is not None:
            from dgf_mav.view.health import LinkMeter

            meter = LinkMeter(len(endpoints))
            taps.append(meter.tap)
        if args.forward:
            from dgf_mav.flight.forward import GcsForwarder

            forwarder = await stack.enter_async_context(GcsForwarder(
                args.forward, len(endpoints), writable=args.forward_writable,
                to_vehicle=lambda i, data: flight.sessions[i].channel.send(data)))
            taps.append(forwarder.tap)
            status.log(f"forwarding {len(endpoints)} vehicle links to {forwarder.endpoint}"
                       + ("" if args.forward_writable else " (read only)"))
        flight = Flight(mission, endpoints, options=options, out_dir=out, status=status, rx_taps=taps,
                        observer=FanOut.of(_BridgeObserver(bridge) if bridge is not None else None, hub))
        stack.callback(status.close)
        if hub is not None:
            stack.callback(attach_view(hub, flight, meter).cancel)
        if bridge is not None:  # supervised by the flight: a crash is a safe stop and exit 4
            flight.attach("mqtt-commands", _pump_commands(bridge, flight))
        if sitl is not None:  # an instance that dies ends the flight: safe stop of the others, exit 3
            flight.attach("sitl-watch", sitl.watch(
                lambda message: flight.fail(LinkError(f"SITL instance died: {message}"))))
        elif swarm is not None:  # the mock child exiting (ports taken, bad arguments) ends it too, exit 3
            flight.attach("mock-watch", swarm.watch(lambda message: flight.fail(LinkError(message))))
        result = await _run_with_signals(flight, status)
        if forwarder is not None:
            result = {**result, "forward": {"to": str(forwarder.endpoint), **forwarder.stats.as_dict()}}
        if sitl is not None and sitl.failed():
            result = {**result, "sitl_error": sitl.failed()}
        return result
    raise AssertionError("unreachable")


async def _pump_commands(bridge: Any, flight: Flight) -> None:
    async for cmd in bridge.commands():
        flight.command(cmd)


async def _run_with_signals(flight: Flight, status: Any) -> dict[str, Any]:
    loop = asyncio.get_running_loop()
    task = asyncio.current_task()
    presses = 0

    def on_signal(sig: signal.Signals) -> None:
        nonlocal presses
        presses += 1
        if presses == 1:
            status.log(f"{sig.name}: safe stop (Hold), press Ctrl-C again to exit at once", warning=True)
            flight.abort(sig.name)
        elif task is not None:
            task.cancel()

    installed = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError, RuntimeError):
            loop.add_signal_handler(sig, on_signal, sig)
            installed.append(sig)
    try:
        return await flight.run()
    except asyncio.CancelledError:
        print("dgf-mav: interrupted: exiting without safe stop", file=sys.stderr)
        return flight.result or {"success": False, "aborted": "interrupted", "n": flight.n}
    finally:
        for sig in installed:
            loop.remove_signal_handler(sig)
