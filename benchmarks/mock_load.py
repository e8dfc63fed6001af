"""Load benchmark of the mock autopilot: can one process serve a big swarm in real time?

Starts ``mock-autopilot`` as a separate process (so its CPU use is its own), counts every
datagram it sends in a receiver process, and compares the simulated time the vehicles report
(time_boot_ms in LOCAL_POSITION_NED) with wall time. Run: ``python benchmarks/mock_load.py``.
Figures are printed; nothing is asserted.
"""
from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import selectors
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from dgf_mav.link.ports import free_udp_block

REPO = Path(__file__).resolve().parents[1]
LPOS, GPI, HB = 32, 33, 0


def _receiver(base: int, count: int, seconds: float, warmup: float, out: "mp.Queue") -> None:
    """Bind base..base+count-1, count datagrams per message id, track max time_boot_ms."""
    sel = selectors.DefaultSelector()
    socks = []
    for i in range(count):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        s.bind(("127.0.0.1", base + i))
        s.setblocking(False)
        sel.register(s, selectors.EVENT_READ, i)
        socks.append(s)
    counts: dict[int, int] = {}
    boot_ms = [0] * count
    first_ms: list[int | None] = [None] * count
    total = 0
    start = time.monotonic()
    t_measure = start + warmup
    end = t_measure + seconds
    measuring = False
    while True:
        now = time.monotonic()
        if now >= end:
            break
        if not measuring and now >= t_measure:
            measuring = True
            counts.clear()
            total = 0
            first_ms = list(boot_ms)
        for key, _ in sel.select(timeout=0.05):
            s, i = key.fileobj, key.data
            while True:
                try:
                    data = s.recv(2048)  # type: ignore[union-attr]
                except BlockingIOError:
                    break
                total += 1
                if len(data) > 10 and data[0] == 0xFD:
                    msgid = data[7] | data[8] << 8 | data[9] << 16
                    counts[msgid] = counts.get(msgid, 0) + 1
                    if msgid == LPOS:
                        # MAVLink 2 trims trailing zero bytes: pad the payload back.
                        payload = data[10 : 10 + min(data[1], 4)].ljust(4, b"\0")
                        boot_ms[i] = max(boot_ms[i], int.from_bytes(payload, "little"))
    sim = [(b - f) / 1000 for b, f in zip(boot_ms, first_ms) if f]
    out.put({"total": total, "counts": counts, "sim_s": sim, "wall_s": seconds})




def run(count: int, lean: bool, seconds: float, warmup: float = 4.0) -> dict:
    base = free_udp_block(count)
    local = free_udp_block(count)
    q: mp.Queue = mp.Queue()
    rx = mp.Process(target=_receiver, args=(base, count, seconds, warmup, q))
    rx.start()
    time.sleep(0.5)
    cmd = [sys.executable, "-m", "mock_autopilot", "--count", str(count), "--base-port", str(base),
           "--local-port-base", str(local)] + (["--lean"] if lean else [])
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        time.sleep(warmup)
        cpu0 = _child_cpu(proc.pid)
        time.sleep(seconds)
        cpu1 = _child_cpu(proc.pid)
        result = q.get(timeout=seconds + 30)
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=20)
        rx.join(timeout=10)
    sim = result["sim_s"]
    expected = {LPOS: 50 if lean else 30, GPI: 50, HB: 1}
    return {
        "count": count,
        "profile": "lean" if lean else "full",
        "datagrams_per_s": result["total"] / seconds,
        "per_vehicle_per_s": result["total"] / seconds / count,
        "lpos_rate": result["counts"].get(LPOS, 0) / seconds / count,
        "gpi_rate": result["counts"].get(GPI, 0) / seconds / count,
        "expected_lpos": expected[LPOS],
        "sim_over_wall_min": min(sim) / seconds if sim else float("nan"),
        "sim_over_wall_mean": sum(sim) / len(sim) / seconds if sim else float("nan"),
        "cpu_percent": 100 * (cpu1 - cpu0) / seconds,
        "exit_code": proc.returncode,
    }


def _child_cpu(pid: int) -> float:
    """User+system CPU seconds of a process, from /proc (Linux)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    ticks = os.sysconf("SC_CLK_TCK")
    return (int(fields[11]) + int(fields[12])) / ticks


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--count", type=int, default=200)
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--full-counts", default="10,25,50,75", help="vehicle counts to try with full streams")
    args = p.parse_args()
    print(f"{'profile':>7} {'N':>4} {'dgram/s':>9} {'per veh/s':>9} {'LPOS Hz':>8} {'GPI Hz':>7} "
          f"{'sim/wall min':>12} {'mean':>6} {'CPU %':>6}")
    rows = [run(args.count, True, args.seconds)]
    for n in (int(x) for x in args.full_counts.split(",") if x):
        rows.append(run(n, False, args.seconds))
    for r in rows:
        print(f"{r['profile']:>7} {r['count']:>4} {r['datagrams_per_s']:>9.0f} {r['per_vehicle_per_s']:>9.1f} "
              f"{r['lpos_rate']:>8.1f} {r['gpi_rate']:>7.1f} {r['sim_over_wall_min']:>12.3f} "
              f"{r['sim_over_wall_mean']:>6.3f} {r['cpu_percent']:>6.0f}", flush=True)


if __name__ == "__main__":
    main()
