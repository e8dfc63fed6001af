"""``dgf-mav identify``: fly the excitation script, fit the response model, write profiles.

One or more vehicles (PX4 or ArduPilot, told apart by their heartbeat) fly the script at
once; each gets ``DIR/profile-<sysid>.yaml`` and its raw record (``DIR/record-<sysid>-*.csv``).
``--from-record`` refits a saved record without flying. The first SIGINT/SIGTERM stops every
vehicle safely (zero velocity until HOLD is acked) and keeps what was recorded; exit codes
as everywhere: 0 ok, 1 the script was stopped or a fit failed, 2 bad input, 3 link failure.
"""
from __future__ import annotations

import argparse
import asyncio
import contextlib
import signal
import time
from dataclasses import replace
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING

from dgf_mav.cli.args import add_common, non_negative_float, positive_float
from dgf_mav.errors import DgfMavError, InputError
from dgf_mav.identify.flyer import ExcitationFailed, IdentifyOptions, fly_script
from dgf_mav.identify.profile import Profile, write_profile
from dgf_mav.identify.record import IdRecord, load_record
from dgf_mav.identify.script import Script, short_script, standard_script
from dgf_mav.identify.steps import mean_step_figures, step_figures, summarise
from dgf_mav.link.urls import parse_urls

if TYPE_CHECKING:  # the fit needs scipy.optimize (half a second): imported when a fit runs
    from dgf_mav.identify.fit import FitResult

__all__ = ["add_parser", "run_identify", "profile_from_fit", "format_fit"]

PROFILE_NAMES = {"px4": "px4", "ardupilot": "ardupilot"}


def _amplitudes(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be comma-separated speeds, got {text!r}") from None
    if not values or not all(0.2 <= v <= 5.0 for v in values):
        raise argparse.ArgumentTypeError(f"speeds must be in 0.2-5 m/s, got {text}")
    return values


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "identify", help="measure how vehicles follow velocity setpoints and write response profiles",
        description="Fly a standard excitation script (velocity steps along north and east at two speeds, "
        "bare, with acceleration feed-forward and as fly sends them, stops, a climb) on each vehicle, fit the "
        "velocity-response model and write DIR/profile-<sysid>.yaml plus the raw record.")
    p.add_argument("urls", nargs="*", metavar="URL", help="vehicle link(s), as for fly --connect")
    p.add_argument("--out", type=Path, help="output directory (default runs/identify-<UTC time>/)")
    p.add_argument("--altitude", type=positive_float, default=10.0, metavar="M",
                   help="hover altitude above the arming point (default 10)")
    p.add_argument("--fence", type=positive_float, default=80.0, metavar="M",
                   help="horizontal fence radius about the arming point (default 80)")
    p.add_argument("--min-altitude", type=positive_float, default=3.0, metavar="M")
    p.add_argument("--max-altitude", type=positive_float, default=40.0, metavar="M")
    p.add_argument("--speeds", type=_amplitudes, default=(1.0, 2.0), metavar="V[,V...]",
                   help="step speeds, m/s (default 1,2)")
    p.add_argument("--step", type=positive_float, default=15.0, metavar="S", help="step length (default 15 s)")
    p.add_argument("--stop", type=positive_float, default=10.0, metavar="S", help="stop length (default 10 s)")
    p.add_argument("--short", action="store_true", help="only the 2 m/s north steps (a quick check)")
    p.add_argument("--time-scale", type=positive_float, default=1.0, metavar="K",
                   help="vehicle seconds per wall second (ArduCopter --speedup K)")
    p.add_argument("--ready-timeout", type=positive_float, default=90.0, metavar="S",
                   help="wall seconds to wait for each vehicle to be ready (default 90)")
    p.add_argument("--land", action="store_true", help="land after the script (default: hold)")
    p.add_argument("--stagger", type=non_negative_float, default=0.0, metavar="S",
                   help="vehicle seconds between one vehicle's script start and the next's (SITL clones "
                        "share one noise sequence: stagger them so a joint fit averages it out)")
    p.add_argument("--model", choices=("auto", "modes", "loop"), default="auto",
                   help="model structure to fit: loop (the autopilot's velocity PID on a draggy point mass), "
                        "modes (dead time, fast and slow modes), or auto (default): loop for PX4, modes otherwise")
    p.add_argument("--from-record", type=Path, metavar="DIR",
                   help="refit the records in DIR (written by an earlier identify) instead of flying")
    add_common(p)
    p.set_defaults(func=run_identify)


def _script(args: argparse.Namespace) -> Script:
    if args.short:
        return short_script(max(args.speeds), step_s=args.step, stop_s=args.stop)
    return standard_script(args.speeds, step_s=args.step, stop_s=args.stop)


def run_identify(args: argparse.Namespace) -> int:
    say = (lambda msg: None) if args.quiet else (lambda msg: print(msg, flush=True))
    if args.min_altitude >= args.max_altitude or not args.min_altitude < args.altitude < args.max_altitude:
        raise InputError("--altitude must lie between --min-altitude and --max-altitude")
    out = args.out or Path("runs") / f"identify-{datetime.now(timezone.utc).strftime('%Y%m%dT%H%M%SZ')}"
    if args.from_record is not None:
        if args.urls:
            raise InputError("give either URLs to fly or --from-record, not both")
        records = _saved_records(args.from_record)
        stopped = None
    else:
        if not args.urls:
            raise InputError("no vehicle URL given (e.g. udpin://0.0.0.0:14540)")
        endpoints = parse_urls(args.urls)
        opt = IdentifyOptions(altitude=args.altitude, fence_radius=args.fence, min_altitude=args.min_altitude,
                              max_altitude=args.max_altitude, time_scale=args.time_scale,
                              ready_timeout_s=args.ready_timeout, land=args.land,
                              stagger_s=args.stagger)
        records, stopped = asyncio.run(_fly(endpoints, _script(args), opt, say))
        for rec in records:
            if len(rec.sp):
                rec.save(out, f"record-{rec.sysid}")
        if stopped is not None:
            say(f"record kept in {out}/ (not fitted: the script did not finish)")
            raise stopped
    from dgf_mav.identify.fit import fit_record

    failed = 0
    for rec in records:
        try:
            result = fit_record(rec, model=model_for(rec.autopilot, args.model))
        except ValueError as err:
            print(f"sysid {rec.sysid}: cannot fit: {err}")
            failed += 1
            continue
        profile = profile_from_fit(rec, result, "identify" if not args.short else "short")
        path = write_profile(profile, out / f"profile-{rec.sysid}.yaml")
        for line in format_fit(rec, result):
            print(line)
        print(f"  profile: {path}")
    failed += _joint_profiles(records, out, "identify" if not args.short else "short", args.model)
    return 1 if failed else 0


def model_for(autopilot: str, model: str) -> str:
    """The structure to fit: as asked, or for ``auto`` the loop model for PX4 (its velocity
    PID and airframe drag are what decides closed-loop flight, docs/response-model.md) and the
    two-mode model for everything else (ArduCopter fits it to 0.04 m/s)."""
    if model != "auto":
        return model
    return "loop" if autopilot == "px4" else "modes"


def _joint_profiles(records: list[IdRecord], out: Path, script: str, model: str = "auto") -> int:
    """One profile per autopilot fitted over all its vehicles' records (when it has several).

    Why: a swarm of one airframe wants one profile, and the joint fit averages out what each
    vehicle's estimator adds (see :func:`dgf_mav.identify.fit.fit_records`)."""
    from dgf_mav.identify.fit import fit_records

    failed = 0
    by_autopilot: dict[str, list[IdRecord]] = {}
    for rec in records:
        by_autopilot.setdefault(rec.autopilot or "vehicle", []).append(rec)
    for autopilot, recs in by_autopilot.items():
        if len(recs) < 2:
            continue
        try:
            result = fit_records(recs, model=model_for(autopilot, model))
        except ValueError as err:
            print(f"{autopilot} (joint): cannot fit: {err}")
            failed += 1
            continue
        profile = profile_from_fit(recs[0], result, script)
        profile = replace(profile, name=f"{autopilot}-joint", steps=mean_step_figures(recs, 2.0),
                          source={**profile.source, "sysid": [rec.sysid for rec in recs]})
        path = write_profile(profile, out / f"profile-{autopilot}-joint.yaml")
        print(f"{autopilot}: one fit over {len(recs)} vehicles' records, {result.samples} samples: RMS "
              f"{result.rms:.3f} m/s horizontal"
              + (f", {result.rms_steps2:.3f} m/s over the 2 m/s steps" if result.rms_steps2 is not None else ""))
        for line in format_fit(recs[0], result)[1:3]:
            print(line)
        print(f"  profile: {path}")
    return failed


async def _fly(endpoints, script: Script, opt: IdentifyOptions, say) -> tuple[list[IdRecord], DgfMavError | None]:
    partial: list = []
    loop = asyncio.get_running_loop()
    task = asyncio.ensure_future(fly_script(endpoints, script, opt, progress=say, partial=partial))
    installed = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError, RuntimeError):
            loop.add_signal_handler(sig, lambda s=sig: (say(f"{s.name}: stopping safely (HOLD)"), task.cancel()))
            installed.append(sig)
    started = time.monotonic()
    try:
        return await task, None
    except asyncio.CancelledError:
        return [get() for get in partial], ExcitationFailed("interrupted: vehicles told to HOLD; partial record kept")
    except ExcitationFailed as err:
        return [get() for get in partial], err
    finally:
        for sig in installed:
            loop.remove_signal_handler(sig)
        say(f"flight time {time.monotonic() - started:.0f} s")


def _saved_records(directory: Path) -> list[IdRecord]:
    stems = sorted(p.name.removesuffix("-setpoints.csv") for p in directory.glob("*-setpoints.csv"))
    if not directory.is_dir() or not stems:
        raise InputError(f"--from-record {directory}: no *-setpoints.csv record there")
    try:
        return [load_record(directory, stem) for stem in stems]
    except (OSError, ValueError) as err:
        raise InputError(f"--from-record {directory}: {err}") from None


def profile_from_fit(rec: IdRecord, result: FitResult, script: str) -> Profile:
    steps = summarise(step_figures(rec, 2.0))
    fit = {"rms_ms": round(result.rms, 4), "rms_2ms_steps_ms": None if result.rms_steps2 is None
           else round(result.rms_steps2, 4), "rms_vertical_ms": round(result.rms_vertical, 4),
           "samples": result.samples}
    source = {"autopilot": rec.autopilot, "sysid": rec.sysid, "script": script,
              "date": datetime.now(timezone.utc).strftime("%Y-%m-%d")}
    return Profile(f"{rec.autopilot or 'vehicle'}-{rec.sysid}", result.params, rec.autopilot, fit, steps, source)


def format_fit(rec: IdRecord, result: FitResult) -> list[str]:
    p = result.params
    steps = summarise(step_figures(rec, 2.0))
    lines = [f"sysid {rec.sysid} ({rec.autopilot}): fit over {result.samples} samples, "
             f"RMS {result.rms:.3f} m/s horizontal"
             + (f", {result.rms_steps2:.3f} m/s over the 2 m/s steps" if result.rms_steps2 is not None else "")
             + f", {result.rms_vertical:.3f} m/s vertical",
             (f"  delay {p.delay:.3f} s, velocity loop P {p.loop_p:.3f} I {p.loop_i:.3f} D {p.loop_d:.3f}, "
              f"drag {p.drag:.3f} 1/s, thrust lag {p.thrust_tau:.3f} s" if p.is_loop else
              f"  delay {p.delay:.3f} s, shaping {p.shaping_tau:.3f} s, fast mode gain {p.fast_gain:.3f} "
              f"tau {p.fast_tau:.3f} s, slow mode gain {p.slow_gain:.3f} tau {p.slow_tau:.2f} s, "
              f"steady-state gain {p.gain:.3f}"),
             f"  feed-forward gain {p.ff_gain:.3f}, accel limit {p.accel_max:.2f} m/s^2, vertical tau "
             f"{p.z_tau:.3f} s gain {p.z_gain:.3f}"]
    if steps["steps"]:
        def show(v, unit):
            return "never" if v is None else f"{v:.2f} {unit}"
        lines.append(f"  2 m/s steps: 63 % at {show(steps['t63_s'], 's')}, 90 % at {show(steps['t90_s'], 's')}, "
                     f"speed reached {show(steps['reached_ms'], 'm/s')}, stop in {show(steps['stop_s'], 's')}")
        truth = summarise(step_figures(rec, 2.0, source="truth")) if len(rec.truth) else None
        if truth and truth["steps"]:
            lines.append(f"  the same on the simulator's truth: 63 % at {show(truth['t63_s'], 's')}, "
                         f"90 % at {show(truth['t90_s'], 's')}, speed reached {show(truth['reached_ms'], 'm/s')}, "
                         f"stop in {show(truth['stop_s'], 's')}")
    return lines
