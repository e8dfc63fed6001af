"""How well a response profile explains a logged flight, phase by phase.

Why: ``dgf-mav identify`` fits a profile on its excitation script, and the live fidelity test
compares the mock with the real autopilot on that script, but a DGF flight asks for things the
script does not: on real ArduCopter the first seconds of the lattice forming from the compressed
spawn disk sent setpoints chattering by 3-4 m/s at 5-10 Hz, the vehicles flew 0.6-1.2 m/s
where the shipped two-mode profile predicted 1.1-2.5, and the flight lost 6 s before its first
grant, while in cruise the same profile fits to 0.01-0.03 m/s. Through this script, 2-6 s
into that flight: 0.45-0.50 m/s RMS on real ArduCopter, 0.15-0.20 on the mock's ArduCopter
flying the same mission, 0.03-0.04 on both from 8 s on. This replays each vehicle's
setpoints, exactly as sent (flight.tlog: SET_POSITION_TARGET_LOCAL_NED), through the profile's
model (``dgf_mav.identify.model.simulate``) in short windows, each started from the measured
velocity (LOCAL_POSITION_NED) with a second of setpoints before it for the dead time, and
prints the horizontal RMS error per window of flight time, for all vehicles together.

    python benchmarks/replay_response.py RECORD --profile ardupilot_copter [--window 2] [--until 40]

RECORD is a flight's output folder; ``--profile`` a shipped name or a profile YAML. Time 0 is
each vehicle's first setpoint. Figures are printed; nothing is asserted.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from pymavlink import mavutil

from dgf_mav.identify.model import simulate
from dgf_mav.identify.profile import load_profile

RATE_HZ = 50.0
HISTORY_S = 1.0  # setpoints before each window, so the dead time starts filled


def read_tlog(tlog: Path) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Per sysid: setpoints (t, vn, ve, vd, an, ae, ad) and telemetry (t, vn, ve, vd), wall time."""
    sent: dict[int, list[tuple]] = {}
    heard: dict[int, list[tuple]] = {}
    log = mavutil.mavlink_connection(str(tlog))
    while (msg := log.recv_match(type=["SET_POSITION_TARGET_LOCAL_NED", "LOCAL_POSITION_NED"])) is not None:
        t = msg._timestamp
        if msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
            sent.setdefault(msg.target_system, []).append((t, msg.vx, msg.vy, msg.vz, msg.afx, msg.afy, msg.afz))
        else:
            heard.setdefault(msg.get_srcSystem(), []).append((t, msg.vx, msg.vy, msg.vz))
    return {sid: (np.nan_to_num(np.array(sent[sid])), np.array(heard[sid]))
            for sid in sorted(sent) if sid in heard and len(sent[sid]) > 10 and len(heard[sid]) > 10}


def window_errors(params, sent: np.ndarray, heard: np.ndarray, window: float, until: float) -> dict[float, np.ndarray]:
    """Horizontal velocity errors of the replayed model, per window start (s after the first setpoint)."""
    t = np.arange(sent[0, 0], min(sent[-1, 0], heard[-1, 0]), 1.0 / RATE_HZ)
    held = np.searchsorted(sent[:, 0], t, side="right") - 1
    v_sp, a_ff = sent[held, 1:4], sent[held, 4:7]
    measured = np.column_stack([np.interp(t, heard[:, 0], heard[:, k]) for k in (1, 2, 3)])
    rel = t - t[0]
    out: dict[float, np.ndarray] = {}
    for start in np.arange(0.0, min(until, rel[-1]), window):
        rows = np.flatnonzero((rel >= start - HISTORY_S) & (rel < start + window))
        if len(rows) < 10:
            continue
        model = simulate(params, t[rows], v_sp[rows], a_ff[rows], v0=measured[rows[0]])
        scored = rel[rows] >= start
        out[float(start)] = np.linalg.norm(model[scored, :2] - measured[rows][scored, :2], axis=1)
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("record", type=Path)
    p.add_argument("--profile", required=True, help="shipped profile name (px4_sih, ardupilot_copter) or a YAML")
    p.add_argument("--window", type=float, default=2.0, help="seconds per window (default 2)")
    p.add_argument("--until", type=float, default=40.0, help="seconds of flight to replay (default 40)")
    args = p.parse_args()
    tlog = args.record / "flight.tlog"
    if not tlog.is_file():
        raise SystemExit(f"{args.record}: no flight.tlog there (give a flight's output folder)")
    try:
        profile = load_profile(args.profile)
    except Exception as err:  # noqa: BLE001 - one line for the user, whatever the loader said
        raise SystemExit(f"--profile {args.profile}: {err}") from None
    vehicles = read_tlog(tlog)
    if not vehicles:
        raise SystemExit(f"{args.record}: no setpoints and telemetry of the same vehicle in flight.tlog")
    per_window: dict[float, list[np.ndarray]] = {}
    for sent, heard in vehicles.values():
        for start, err in window_errors(profile.params, sent, heard, args.window, args.until).items():
            per_window.setdefault(start, []).append(err)
    print(f"{args.record} through {profile.name}: {len(vehicles)} vehicles, horizontal RMS per {args.window:g} s window")
    print(f"{'from s':>7} {'RMS m/s':>8} {'max m/s':>8}")
    for start in sorted(per_window):
        err = np.concatenate(per_window[start])
        print(f"{start:7.1f} {np.sqrt(np.mean(err ** 2)):8.3f} {err.max():8.3f}")


if __name__ == "__main__":
    main()
