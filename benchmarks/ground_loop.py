"""Ground loop under load: N mock vehicles in real time, the full flight at 20 Hz.

Each size flies the real thing (embedded mock swarm in a child process, real UDP, message
intervals, prediction, the DGF core) for ``--duration`` mission seconds of the DGF phase and
prints the loop's own figures from metrics.json: cycles, overruns, cycle-time percentiles and
telemetry age. Target: N=100 with <= 1 % overruns and p99 < 25 ms on a 2-core machine.

    python benchmarks/ground_loop.py [--sizes 10,50,100,200] [--duration 20]
"""
from __future__ import annotations

import argparse
import asyncio
import json
import tempfile
from pathlib import Path

from dgf_mav.flight.embedded import EmbeddedSwarm
from dgf_mav.flight.status import StatusView
from dgf_mav.flight.flight import Flight, FlightOptions
from dgf_mav.mission import load_mission

ROOT = Path(__file__).resolve().parents[1]


async def fly(n: int, duration: float, out: Path, telemetry_hz: float) -> dict:
    mission_path = ROOT / "missions" / "two_holes.yaml"
    mission = load_mission(mission_path).with_overrides(**{"swarm.count": n, "control.duration_s": duration})
    async with EmbeddedSwarm(mission_path, n, time_scale=1.0) as swarm:
        flight = Flight(mission, swarm.endpoints, out_dir=out, status=StatusView(quiet=True),
                        options=FlightOptions(time_scale=1.0, ready_timeout_s=60.0, position_hz=telemetry_hz))
        return await flight.run()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="10,50,100,200")
    ap.add_argument("--duration", type=float, default=20.0, help="mission seconds of the DGF phase")
    ap.add_argument("--telemetry-hz", type=float, default=50.0)
    args = ap.parse_args()
    print(f"{'N':>5} {'cycles':>7} {'overruns':>9} {'ratio':>7} {'p50 ms':>7} {'p99 ms':>7} {'max ms':>7} "
          f"{'age p50':>8} {'age p99':>8} {'rate Hz':>8}")
    for n in (int(x) for x in args.sizes.split(",")):
        with tempfile.TemporaryDirectory() as tmp:
            try:
                m = asyncio.run(fly(n, args.duration, Path(tmp) / "run", args.telemetry_hz))
            except Exception as err:  # report and go on to the next size
                print(f"{n:>5} failed: {err}")
                continue
        loop = m["loop"]
        print(f"{n:>5} {loop['cycles']:>7} {loop['overruns']:>9} {100 * (loop['overrun_ratio'] or 0):>6.2f}% "
              f"{loop['p50_ms']:>7.2f} {loop['p99_ms']:>7.2f} {loop['max_ms']:>7.2f} "
              f"{loop['telemetry_age_ms_p50']:>8.1f} {loop['telemetry_age_ms_p99']:>8.1f} {loop['rate_hz']:>8.2f}",
              flush=True)
        if n == max(int(x) for x in args.sizes.split(",")):
            print(json.dumps({"n": n, "loop": loop, "link": m["link"]}, indent=None))


if __name__ == "__main__":
    main()
