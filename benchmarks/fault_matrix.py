"""Fault matrix: fly N=8 through every link fault and attack, print the outcome table.

Each row is one real flight (in-process Flight and mock swarm over UDP, time scale 4, the
scenarios of tests/hardening/scenarios.py). Columns: success, safe stop (all out of OFFBOARD
and at rest afterwards), collisions, min pair distance, passage time, and what the record
(events.jsonl / metrics.json) says happened.

    python benchmarks/fault_matrix.py [--only NAME,...]
"""
from __future__ import annotations

import argparse
import asyncio
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dgf_mav.link.codec import SigningConfig  # noqa: E402
from tests.hardening.scenarios import (  # noqa: E402
    hostile_sender, intruder_on_url, link_faults, reboot_vehicle, row, run_scenario)


def scenarios() -> dict[str, dict]:
    key = SigningConfig.from_hex("6b" * 32)
    from tests.hardening.test_hostile_input import signing_attack
    return {
        "clean": {},
        "loss 10%": {"swarm_kwargs": link_faults(0.1, 0, 0, 0)},
        "loss 20%": {"swarm_kwargs": link_faults(0.2, 0, 0, 0)},
        "delay 50±20 ms": {"swarm_kwargs": link_faults(0, 50, 20, 0)},
        "delay 100±40 ms": {"swarm_kwargs": link_faults(0, 100, 40, 0)},
        "dup 20% + reorder": {"swarm_kwargs": link_faults(0, 20, 20, 0.2)},
        "20% + 100±40 ms + dup 20%": {"swarm_kwargs": link_faults(0.2, 100, 40, 0.2)},
        "reboot uav 2 at t=15": {"during": reboot_vehicle(2, 15.0)},
        "sysid collision (1,1)": {"n": 4, "swarm_kwargs": {"sysids": [1, 1, 3, 4]}},
        "2 sysids on one URL": {"intruder": intruder_on_url(0, 42)},
        "30k hostile datagrams": {"during": hostile_sender(30000, 2500.0)},
        "signed + attacker": {"swarm_kwargs": {"signing": key}, "options": {"signing": key},
                              "during": signing_attack()},
    }


def fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.2f}"
    if isinstance(v, (list, dict)):
        return ",".join(f"{k}={x}" for k, x in v.items()) if isinstance(v, dict) else ",".join(map(str, v)) or "-"
    return str(v)


async def main(only: list[str] | None) -> None:
    cols = ["scenario", "success", "safe_stop", "collisions", "wall", "min_pair_m", "passage_s", "passed", "excluded",
            "record", "rejected", "error"]
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for name, kw in scenarios().items():
        if only and name not in only:
            continue
        with tempfile.TemporaryDirectory() as tmp:
            o = await run_scenario(name, Path(tmp) / "run", **kw)
        r = row(o)
        if r["error"]:
            r["error"] = r["error"][:90]
        print("| " + " | ".join(fmt(r[c]) for c in cols) + " |", flush=True)


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", help="comma-separated scenario names")
    a = ap.parse_args()
    asyncio.run(main(a.only.split(",") if a.only else None))
