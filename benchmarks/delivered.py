"""How much of the acceleration guidance asked for the vehicles actually delivered, per flight.

Why: a predictor and a model inverse that credit a vehicle with a response it does not give
fail quietly: the controller keeps asking, the vehicle keeps not doing it, and the flight is
merely slow or, when it is braking that is not delivered, a UAV runs past its target. On real
PX4 SIH, with the profile's open-loop feed-forward gain (1.14), vehicles delivered a median of
~10 % of any acceleration asked for a second or more, in ~700 such windows per N=8 flight; on
the gain refitted over fly's own loop (0.774), 51-107 windows and 52-79 %
(docs/response-model.md).

The figure, from flight.tlog alone (what was sent and what the vehicles reported): every
setpoint whose feed-forward is above ``--min-accel`` and stays within 45 degrees of that
direction and above 70 % of that size for the next second opens a window; the vehicle's
reported velocity change over that second along the asked direction, divided by the asked
acceleration, is what it delivered. Windows are split by whether ``v_sp`` was behind the
reported velocity along the acceleration (guidance leaving it all to the feed-forward).
ArduCopter flights show no windows: fly sends ArduCopter velocity-only setpoints.

    python benchmarks/delivered.py RECORD [RECORD ...] [--min-accel 0.4]
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from pymavlink import mavutil


def windows(tlog: Path, min_accel: float) -> dict[bool, list[float]]:
    """Delivered fractions of the sustained-acceleration windows, keyed by 'v_sp behind'."""
    link = mavutil.mavlink_connection(str(tlog), dialect="common")
    vel: dict[int, list[tuple[float, float, float]]] = {}
    cmds: dict[int, list[tuple[float, float, float, float, float]]] = {}
    while (msg := link.recv_match(blocking=False)) is not None:
        kind = msg.get_type()
        if kind == "LOCAL_POSITION_NED":
            vel.setdefault(msg.get_srcSystem(), []).append((msg._timestamp, msg.vx, msg.vy))
        elif kind == "SET_POSITION_TARGET_LOCAL_NED":
            cmds.setdefault(msg.target_system, []).append((msg._timestamp, msg.vx, msg.vy, msg.afx, msg.afy))
    out: dict[bool, list[float]] = {True: [], False: []}
    for sysid, sent in cmds.items():
        if sysid not in vel:
            continue
        v, c = np.array(vel[sysid]), np.array(sent)
        for k in range(0, len(c), 5):
            t, vx, vy, ax, ay = c[k]
            a = np.array([ax, ay])
            size = float(np.linalg.norm(a))
            if size < min_accel:
                continue
            ahead = c[(c[:, 0] >= t) & (c[:, 0] < t + 1.0)]
            if len(ahead) < 10 or np.min(ahead[:, 3:5] @ a / size) < 0.7 * size:
                continue
            i0, i1 = np.searchsorted(v[:, 0], t), np.searchsorted(v[:, 0], t + 1.0)
            if i1 >= len(v):
                continue
            dv = v[i1, 1:3] - v[i0, 1:3]
            behind = bool((np.array([vx, vy]) - v[i0, 1:3]) @ a / size < 0)
            out[behind].append(float(dv @ a / size) / size)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("records", nargs="+", type=Path, help="flight record folders (with flight.tlog)")
    ap.add_argument("--min-accel", type=float, default=0.4, help="m/s^2 of feed-forward that opens a window")
    args = ap.parse_args()
    print(f"{'record':40s} {'windows':>8s} {'delivered':>10s} {'v_sp behind':>12s}")
    for rec in args.records:
        tlog = rec / "flight.tlog"
        if not tlog.is_file():
            print(f"{str(rec)[-40:]:40s} no flight.tlog")
            continue
        w = windows(tlog, args.min_accel)
        every = w[True] + w[False]
        median = f"{np.median(every):.0%}" if every else "-"
        print(f"{str(rec)[-40:]:40s} {len(every):8d} {median:>10s} {len(w[True]):12d}")


if __name__ == "__main__":
    main()
