"""Does watching cost the swarm anything? Loop figures with no page and with three open pages.

Flies the same mission twice in real time through the CLI (embedded mock swarm, real UDP):
once plain, once with ``--view`` and three headless Chromium pages connected to the live
page for the whole flight. Prints the loop's cycle-time percentiles, lateness and overruns
from each run's metrics.json, and what the view sent and dropped. First, without flying,
what one frame costs the event loop by swarm size. Run it alone on the machine
(``flock /tmp/dgf-rt.lock python benchmarks/view_load.py``): it is timing.

    python benchmarks/view_load.py [--n 8] [--duration 30] [--pages 3] [--sockets]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path
from typing import Any

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def mission_file(tmp: Path, n: int, duration: float) -> Path:
    from dgf_mav.mission import load_mission

    mission = load_mission(ROOT / "missions" / "two_holes.yaml").with_overrides(
        **{"swarm.count": n, "control.duration_s": duration})
    path = tmp / "mission.yaml"
    path.write_text(yaml.safe_dump(mission.model_dump(mode="json"), sort_keys=False))
    return path


READERS = """
import asyncio, sys, aiohttp
async def read(url):
    async with aiohttp.ClientSession() as s:
        async with s.ws_connect(url) as ws:
            async for _ in ws:
                pass
url = sys.argv[1].split("?")[0].replace("http://", "ws://").rstrip("/") + "/ws"
async def main():
    await asyncio.gather(*(read(url) for _ in range(int(sys.argv[2]))), return_exceptions=True)
asyncio.run(main())
"""


def fly(mission: Path, out: Path, *, view: bool, pages: int,
        sockets: bool = False) -> tuple[dict[str, Any], dict[str, Any] | None]:
    cmd = [sys.executable, "-m", "dgf_mav.cli", "fly", str(mission), "--out", str(out), "--quiet",
           "--ready-timeout", "60"]
    if view:
        cmd += ["--view", "127.0.0.1:0"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"))
    stats: dict[str, Any] | None = None
    driver = readers = None
    try:
        if view:
            url = ""
            for line in proc.stdout:  # type: ignore[union-attr]
                if line.startswith("view: "):
                    url = line.split()[1]
                    break
            if not url:
                raise SystemExit("fly printed no view URL")
            threading.Thread(target=lambda: [None for _ in proc.stdout], daemon=True).start()  # type: ignore[union-attr]
            if sockets:  # plain WebSocket readers in another process: the server's cost alone
                readers = subprocess.Popen([sys.executable, "-c", READERS, url, str(pages)], cwd=ROOT)
            else:
                from tests.view.browser import close_browser, start_browser

                driver = start_browser()
                driver.get(url)
                for _ in range(pages - 1):
                    driver.switch_to.new_window("window")  # separate windows: all three draw
                    driver.get(url)
            api = url.split("?")[0].rstrip("/") + "/api/stats"
            while proc.poll() is None:
                try:
                    with urllib.request.urlopen(api, timeout=2) as r:
                        stats = json.loads(r.read())
                except OSError:
                    pass
                time.sleep(1.0)
        else:
            for _ in proc.stdout:  # type: ignore[union-attr]
                pass
        proc.wait(600)
    finally:
        if driver is not None:
            close_browser(driver)
        if readers is not None:
            readers.kill()
            readers.wait()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return json.loads((out / "metrics.json").read_text()), stats


def frame_cost(sizes: list[int], repeat: int = 200) -> None:
    """What the view adds to the flight's event loop per frame (at most 10 per second), by N."""
    from dgf_mav.mission import load_mission
    from dgf_mav.view import LiveHub

    mission = load_mission(ROOT / "missions" / "two_holes.yaml")
    print(f"{'N':>5} {'on_state us':>12} {'frame ms':>9} {'bytes':>7}   (frame = derive queues + encode, once for all pages)")
    for n in sizes:
        hub = LiveHub(mission)
        snap = {"t": 1.0, "phase": "dgf", "paused": False, "n": n, "holes": ["A", "B"],
                "vehicles": [{"id": i, "q": [float(i), 2.0], "alt": 10.0, "p": [1.0, 0.5], "state": i % 5,
                              "hole": "AB"[i % 2], "passed": False, "active": True, "excluded": False, "age_ms": 12.3}
                             for i in range(n)]}
        t0 = time.perf_counter()
        for _ in range(repeat):
            hub.on_state(dict(snap))
            hub._build()  # noqa: SLF001 - the broadcaster's per-frame work, measured alone
        build = (time.perf_counter() - t0) / repeat
        t0 = time.perf_counter()
        for _ in range(20 * repeat):
            hub.on_state(snap)
        call = (time.perf_counter() - t0) / (20 * repeat)
        print(f"{n:>5} {call * 1e6:>12.2f} {build * 1e3:>9.3f} {len(hub._frame_text):>7}")  # noqa: SLF001


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=8)
    ap.add_argument("--duration", type=float, default=30.0, help="mission seconds of the DGF phase")
    ap.add_argument("--pages", type=int, default=3)
    ap.add_argument("--frame-sizes", default="8,28,100,300", help="N for the per-frame cost table")
    ap.add_argument("--sockets", action="store_true",
                    help="a third run with plain WebSocket readers instead of browsers: the server's share")
    args = ap.parse_args()
    frame_cost([int(x) for x in args.frame_sizes.split(",")])
    print(f"N={args.n}, real time, DGF phase {args.duration:g} s, loop period 50 ms")
    print(f"{'run':<16} {'cycles':>7} {'overruns':>9} {'p50 ms':>7} {'p99 ms':>7} {'max ms':>7} {'late p99':>9} "
          f"{'rate Hz':>8}  view")
    with tempfile.TemporaryDirectory() as tmp:
        mission = mission_file(Path(tmp), args.n, args.duration)
        runs = [("no page", False, False), (f"{args.pages} pages", True, False)]
        if args.sockets:
            runs.append((f"{args.pages} sockets", True, True))
        for label, view, sockets in runs:
            m, stats = fly(mission, Path(tmp) / label.replace(" ", "_"), view=view, pages=args.pages, sockets=sockets)
            loop = m["loop"]
            seen = (f"clients {stats['clients']}, frames sent {stats['frames_sent']}, dropped {stats['frames_dropped']}"
                    if stats else "-")
            print(f"{label:<16} {loop['cycles']:>7} {loop['overruns']:>9} {loop['p50_ms']:>7.3f} {loop['p99_ms']:>7.3f} "
                  f"{loop['max_ms']:>7.3f} {loop['late_p99_ms']:>9.3f} {loop['rate_hz']:>8.3f}  {seen}")


if __name__ == "__main__":
    main()
