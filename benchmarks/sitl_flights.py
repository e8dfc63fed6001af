"""Real SITL against the mock, flight by flight: the table of the README's "Flying real SITL".

Each configuration is flown with ``dgf-mav fly`` exactly as a user would (the SITL swarm
embedded with ``--px4`` / ``--ardupilot`` / ``--autopilot``; the mock embedded by default,
with the personality the SITL autopilot has), and the figures come from the record's
metrics.json: passage time, minimum pair distance (estimates, and simulator truth where the
autopilot streams it), collisions, wall contacts, top speed, the control loop's p99.

    flock /tmp/dgf-rt.lock python benchmarks/sitl_flights.py [--only px4-8,mock-px4-8,...] [--out DIR]

It needs DGF_PX4_SITL / DGF_ARDUPILOT_SITL for the SITL rows; rows it cannot fly are
reported as skipped. Real-time and CPU-heavy: run it under the lock, alone.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MISSION = str(REPO / "missions" / "two_holes.yaml")

# name: (fly arguments, environment variables it needs)
CONFIGS: dict[str, tuple[list[str], list[str]]] = {
    "mock-px4-8": ([], []),
    "px4-8": (["--px4"], ["DGF_PX4_SITL"]),
    "mock-ardupilot-8": (["--connect", "udpin://127.0.0.1:14640-14647"], []),  # mock started separately
    # ArduCopter at --speedup 2, not 4: on 2 cores, 8 instances at 4x left the 80 Hz loop overrunning
    # half its periods (telemetry 175 ms old) and 3 of 4 flights collided on 2026-12-16; at 2x the same
    # hour, 2 of 2 were clean (overruns 0.2 %, telemetry 16 ms old).
    "ardupilot-8": (["--ardupilot", "--ready-timeout", "120", "--time-scale", "2"], ["DGF_ARDUPILOT_SITL"]),
    "mixed-4-4": (["--autopilot", "px4:4,ardupilot:4", "--ready-timeout", "150"], ["DGF_PX4_SITL", "DGF_ARDUPILOT_SITL"]),
}


def row(name: str, m: dict, wall: float) -> str:
    t = m.get("truth") or {}
    loop = m.get("loop") or {}

    def f(v: object, fmt: str = "{:.2f}") -> str:
        if v is None:
            return "–"
        if isinstance(v, bool):
            return "yes" if v else "no"
        return fmt.format(v) if isinstance(v, float) else str(v)

    why = f", aborted: {m['aborted']}" if m.get("aborted") else ""
    return (f"| {name} | {f(m.get('success'))} ({m.get('judged_on', 'estimate')}{why}) | {m.get('passed')}/{m.get('n')} | "
            f"{f(m.get('passage_time_s'), '{:.1f}')} | {f(m.get('min_pair_distance_m'))} / {f(t.get('min_pair_distance_m'))} | "
            f"{f(m.get('collisions'))} / {f(t.get('collisions'))} | {f(m.get('wall_crashes'))} / {f(t.get('wall_crashes'))} | "
            f"{f(m.get('max_speed_ms'))} / {f(t.get('max_speed_ms'))} | {f(loop.get('p99_ms'))} | {wall:.0f} |")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", help="comma list of: " + ", ".join(CONFIGS))
    ap.add_argument("--out", type=Path, default=Path("runs") / f"sitl-bench-{time.strftime('%Y%m%dT%H%M%S')}")
    args = ap.parse_args()
    names = args.only.split(",") if args.only else list(CONFIGS)
    print("| flight | success (judged on) | through | passage s | min pair m est / truth | collisions est / truth "
          "| wall contacts est / truth | top speed m/s est / truth | loop p99 ms | wall s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in names:
        if name not in CONFIGS:
            print(f"unknown configuration {name!r}", file=sys.stderr)
            return 2
        extra, needs = CONFIGS[name]
        missing = [v for v in needs if not os.environ.get(v)]
        if missing:
            print(f"| {name} | skipped: {', '.join(missing)} not set | | | | | | | | |")
            continue
        rec = args.out / name
        started = time.monotonic()
        mock = None
        if name == "mock-ardupilot-8":  # fly embeds only the PX4 personality; this one runs beside it
            mock = subprocess.Popen([sys.executable, "-m", "mock_autopilot", "--autopilot", "ardupilot", "--count", "8",
                                     "--spawn", MISSION, "--base-port", "14640", "--local-port-base", "14680",
                                     "--no-gcs", "--watch-parent", str(os.getpid())], cwd=REPO,
                                    stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        proc = subprocess.run([sys.executable, "-m", "dgf_mav", "fly", MISSION, *extra, "--out", str(rec), "--quiet"],
                              cwd=REPO, capture_output=True, text=True, stdin=subprocess.DEVNULL)
        wall = time.monotonic() - started
        if mock is not None:
            mock.terminate()
            mock.wait(10)
        metrics_path = rec / "metrics.json"
        if not metrics_path.exists():
            last = (proc.stderr.strip().splitlines() or ["?"])[-1]
            print(f"| {name} | exit {proc.returncode}: {last} | | | | | | | | {wall:.0f} |")
            continue
        print(row(name, json.loads(metrics_path.read_text()), wall), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
