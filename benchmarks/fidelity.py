"""Fidelity figures: the mock against real SITL, and real SITL flights against the simulator.

Two tables (issue "Fidelity"):

``steps``: the 2 m/s step script (``dgf-mav identify --short``'s) flown on one real instance
of each autopilot and on the mock with that firmware's default profile: time to 63 % and
90 %, speed reached, stop time, and the RMS of the velocity difference (goal: RMS <= 0.15
m/s, 63 % and stop within 20 %, speed within 0.1 m/s).

``flights``: ``two_holes.yaml`` N=8 flown on real SITL (``fly --px4`` / ``--ardupilot``, homes
at the mission's spawn points, by the launcher) ``--runs`` times, on the mock with the same
personality, and by ``dgf-mav sim`` from the same start positions: passage time (goal <= 1.15x
sim), minimum pair distance after 10 s (truth where streamed; goal >= 4.2 m), the swarm's
total horizontal path (goal <= 1.1x sim; zig-zag shows here) and mock vs real passage (<= 10 %).

    flock /tmp/dgf-rt.lock python benchmarks/fidelity.py [--only steps,flights] [--autopilots px4,ardupilot] [--runs 3]

Needs DGF_PX4_SITL / DGF_ARDUPILOT_SITL; what it cannot fly is reported as skipped.
"""
from __future__ import annotations

import argparse
import asyncio
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
MISSION = REPO / "missions" / "two_holes.yaml"
ENV = {"px4": "DGF_PX4_SITL", "ardupilot": "DGF_ARDUPILOT_SITL"}


def _f(v: object, fmt: str = "{:.2f}") -> str:
    return "–" if v is None else fmt.format(v) if isinstance(v, (int, float)) else str(v)


# ---- steps ---------------------------------------------------------------------------------
def steps(autopilots: list[str], out: Path) -> None:
    from dgf_mav.identify.flyer import IdentifyOptions, fly_script
    from dgf_mav.identify.script import short_script
    from dgf_mav.identify.steps import step_figures, summarise
    from dgf_mav.link.urls import parse_urls
    from dgf_mav.mission import load_mission
    from dgf_mav.sitl import SitlSwarm, find_build, homes_for
    from tests.sitl.test_fidelity import _mock, velocity_rms

    print("| vehicle | 63 % s | 90 % s | speed reached m/s | stop s | RMS vs real m/s |")
    print("|---|---|---|---|---|---|")
    for ap in autopilots:
        folder = os.environ.get(ENV[ap])
        if not folder:
            print(f"| {ap} | skipped: {ENV[ap]} not set | | | | |")
            continue
        homes = homes_for(load_mission(MISSION), 1)
        with SitlSwarm([ap], {ap: find_build(ap, folder)}, homes, out / f"steps-{ap}") as swarm:
            swarm.start()
            swarm.wait_heartbeats()
            real = asyncio.run(fly_script(parse_urls([swarm.url]), short_script(),
                                          IdentifyOptions(ready_timeout_s=180.0, land=True), progress=lambda m: None))[0]
        mock = asyncio.run(_mock(ap))
        rms = velocity_rms(real, mock)
        for name, rec, err in ((f"{ap} SITL", real, None), (f"mock {ap}", mock, rms)):
            s = summarise(step_figures(rec, 2.0))
            print(f"| {name} | {_f(s['t63_s'])} | {_f(s['t90_s']) if s['t90_s'] else 'never'} | "
                  f"{_f(s['reached_ms'])} | {_f(s['stop_s'])} | {_f(err, '{:.3f}')} |", flush=True)


# ---- flights -------------------------------------------------------------------------------
def path_length(record: Path) -> float | None:
    """Total horizontal path of the swarm (truth where the record has it), metres."""
    from dgf_mav.record import read_record

    try:
        rec = read_record(record)
    except Exception:  # noqa: BLE001 - a missing or torn record is reported as no figure
        return None
    q = None
    if rec.truth is not None and len(rec.truth) > 1 and "q" in rec.truth.dtype.names:
        q = np.asarray(rec.truth["q"], dtype=float)[:, :, :2]
        q = q[np.isfinite(q).all(axis=(1, 2))]
    if q is None or len(q) < 2:
        q = np.asarray(rec.samples["q"], dtype=float)
    return float(np.linalg.norm(np.diff(q, axis=0), axis=2).sum())


def _run(args: list[str], out: Path) -> tuple[dict | None, float | None, str]:
    proc = subprocess.run([sys.executable, "-m", "dgf_mav", *args, "--out", str(out), "--quiet"], cwd=REPO,
                          capture_output=True, text=True, stdin=subprocess.DEVNULL)
    path = out / "metrics.json"
    if not path.exists():
        return None, None, (proc.stderr.strip().splitlines() or ["?"])[-1]
    return json.loads(path.read_text()), path_length(out), ""


def flights(autopilots: list[str], runs: int, out: Path) -> None:
    sim, sim_path, err = _run(["sim", str(MISSION)], out / "sim")
    if sim is None:
        print(f"sim failed: {err}")
        return
    t_sim = sim.get("passage_time_s")
    print(f"sim: passage {_f(t_sim, '{:.1f}')} s, min pair {_f(sim.get('min_pair_distance_m'))} m, "
          f"path {_f(sim_path, '{:.0f}')} m")
    print("| flight | success | passage s (x sim) | min pair after 10 s m (truth) | path m (x sim) | "
          "prediction RMS 0.1/0.3/0.5 s m |")
    print("|---|---|---|---|---|---|")
    for ap in autopilots:
        rows: list[tuple[str, list[str]]] = [(f"mock {ap}", ["fly", str(MISSION)] + (
            [] if ap == "px4" else ["--connect", "udpin://127.0.0.1:14640-14647"]))]
        if os.environ.get(ENV[ap]):
            extra = ["--px4"] if ap == "px4" else ["--ardupilot", "--ready-timeout", "150"]
            rows += [(f"{ap} SITL run {k + 1}", ["fly", str(MISSION), *extra]) for k in range(runs)]
        else:
            print(f"| {ap} SITL | skipped: {ENV[ap]} not set | | | | |")
        passages: dict[str, list[float]] = {"mock": [], "real": []}
        for name, args in rows:
            mock = None
            if name == "mock ardupilot":  # fly embeds the PX4 personality only; this one runs beside it
                mock = subprocess.Popen([sys.executable, "-m", "mock_autopilot", "--autopilot", "ardupilot", "--count",
                                         "8", "--spawn", str(MISSION), "--base-port", "14640", "--local-port-base",
                                         "14680", "--no-gcs", "--watch-parent", str(os.getpid())], cwd=REPO,
                                        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            m, plen, err = _run(args, out / name.replace(" ", "-"))
            if mock is not None:
                mock.terminate()
                mock.wait(10)
            if m is None:
                print(f"| {name} | failed: {err} | | | | |")
                continue
            truth = m.get("truth") or {}
            t = m.get("passage_time_s")
            if t is not None:
                passages["mock" if name.startswith("mock") else "real"].append(t)
            rms = (m.get("predictor") or {}).get("rms_m") or {}
            ratio = f" ({t / t_sim:.2f}x)" if t and t_sim else ""
            pratio = f" ({plen / sim_path:.2f}x)" if plen and sim_path else ""
            print(f"| {name} | {m.get('success')} {m.get('passed')}/{m.get('n')} | {_f(t, '{:.1f}')}{ratio} | "
                  f"{_f(m.get('min_pair_distance_m'))} ({_f(truth.get('min_pair_distance_m'))}) | "
                  f"{_f(plen, '{:.0f}')}{pratio} | {_f(rms.get('0.1'), '{:.3f}')}/{_f(rms.get('0.3'), '{:.3f}')}/"
                  f"{_f(rms.get('0.5'), '{:.3f}')} |", flush=True)
        if passages["mock"] and passages["real"]:
            real = float(np.mean(passages["real"]))
            print(f"{ap}: mock passage {passages['mock'][0]:.1f} s vs real mean {real:.1f} s: "
                  f"{abs(passages['mock'][0] - real) / real * 100:.0f} % apart (goal <= 10 %)")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="steps,flights")
    ap.add_argument("--autopilots", default="px4,ardupilot")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--out", type=Path, default=Path("runs") / f"fidelity-{time.strftime('%Y%m%dT%H%M%S')}")
    args = ap.parse_args()
    aps = [a for a in args.autopilots.split(",") if a in ENV]
    parts = args.only.split(",")
    if "steps" in parts:
        steps(aps, args.out)
    if "flights" in parts:
        flights(aps, args.runs, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
