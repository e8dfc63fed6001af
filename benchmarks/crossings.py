"""Where each UAV crossed each wall, by estimate and by simulator truth, and how consistent the
vehicles' own velocity reports were with their own positions.

Why: on real PX4 SIH the flights that failed touched a hole's edge on truth while their
estimates read clear. Two figures tell the story and neither is in metrics.json:

- the crossing offset: how far from the hole's axis the UAV was at the wall plane (estimate
  and truth), the sideways speed it still had there, and the margin left to the edge
  (half the hole width less half the vehicle width less the offset);
- the report bias: a vehicle's reported velocity minus the rate at which its own reported
  position moves (LOCAL_POSITION_NED, over 1 s windows, from flight.tlog). An autopilot flies
  its velocity estimate; where that is biased against its position, a controller that damps
  the reported velocity leaves the vehicle drifting.

    python benchmarks/crossings.py RECORD [RECORD ...] [--bias]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from dgf_mav.analysis.crossings import crossing_table  # noqa: E402
from dgf_mav.analysis.report_bias import report_bias  # noqa: E402


def bias_by_vehicle(tlog: Path, window: float = 1.0) -> dict[int, tuple[float, float, float]]:
    """Per system id: (std N, std E, correlation time s) of :func:`report_bias` over the
    flight, from LOCAL_POSITION_NED stamped with the vehicle's own clock."""
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(str(tlog), dialect="common")
    rows: dict[int, list[tuple[float, ...]]] = {}
    while (msg := conn.recv_match(type="LOCAL_POSITION_NED")) is not None:
        rows.setdefault(msg.get_srcSystem(), []).append((msg.time_boot_ms / 1e3, msg.x, msg.y, msg.vx, msg.vy))
    out = {}
    for sysid, data in sorted(rows.items()):
        a = np.array(data)
        a = a[np.unique(a[:, 0], return_index=True)[1]]  # sorted by vehicle time, duplicates dropped
        if len(a) < 50:
            continue
        bias = report_bias(a[:, 0], a[:, 1:3], a[:, 3:5], window)
        corrs = []
        for k in range(2):
            centred = bias[:, k] - bias[:, k].mean()
            ac = np.correlate(centred, centred, "full")[len(centred) - 1:]
            corrs.append(float(np.argmax(ac / ac[0] < np.exp(-1)) * 0.1))
        out[sysid] = (float(bias[:, 0].std()), float(bias[:, 1].std()), float(np.mean(corrs)))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("records", nargs="+", type=Path)
    ap.add_argument("--bias", action="store_true", help="also the report bias from each flight.tlog")
    args = ap.parse_args(argv)
    for record in args.records:
        rows = crossing_table(record)
        print(f"{record}: {len(rows)} crossings")
        print("  wall uav hole      t   est off  side m/s  est margin  truth off  truth margin")
        for r in rows:
            truth = (f"{r['truth_offset']:+9.2f}  {r['truth_margin']:12.2f}" if "truth_offset" in r else "        –             –")
            print(f"  {r['wall']:4d} {r['uav']:3d} {r['hole']:>4} {r['t']:6.1f} {r['est_offset']:+9.2f} "
                  f"{r['side_speed']:+9.2f} {r['est_margin']:11.2f}  {truth}")
        if rows:
            worst_est = min(r["est_margin"] for r in rows)
            line = f"  least margin: estimate {worst_est:.2f} m"
            if any("truth_margin" in r for r in rows):
                line += f", truth {min(r['truth_margin'] for r in rows if 'truth_margin' in r):.2f} m"
            line += f"; mean |offset| estimate {np.mean([abs(r['est_offset']) for r in rows]):.2f} m"
            print(line)
        if args.bias and (record / "flight.tlog").exists():
            for sysid, (sn, se, tc) in bias_by_vehicle(record / "flight.tlog").items():
                print(f"  system {sysid}: report bias std N {sn:.2f} E {se:.2f} m/s, correlation {tc:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
