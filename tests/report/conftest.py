"""Records to draw: synthetic ones written by the real RecordWriter, and a real sim record."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dgf_mav.mission import load_mission
from dgf_mav.record import RecordWriter

ROOT = Path(__file__).resolve().parents[2]
TWO_HOLES = ROOT / "missions" / "two_holes.yaml"


def synthetic_record(out: Path, *, n: int = 6, rows: int = 400, close: bool = True, torn: bool = False) -> Path:
    """A swarm flying north through the two holes, half each; states follow the DGF sequence."""
    mission = load_mission(TWO_HOLES).with_overrides(**{"swarm.count": n})
    writer = RecordWriter(out, mission, n, hole_names=["A", "B"])
    rng = np.random.default_rng(1)
    east0 = rng.uniform(-8, 8, n)
    hole = np.arange(n) % 2  # 0 → A at east +15, 1 → B at east -15
    hole_east = np.where(hole == 0, 15.0, -15.0)
    dt = 0.05
    writer.event(0.0, "start", n=n)
    for k in range(rows):
        t = k * dt
        f = k / max(rows - 1, 1)
        north = -5.0 + 80.0 * f + 0.5 * np.arange(n)
        east = east0 + (hole_east - east0) * min(1.0, 2 * f)
        q = np.column_stack([north, east])
        p = np.column_stack([np.full(n, 80.0 / (rows * dt)), np.full(n, 0.1)])
        through = north > 50.0
        state = np.where(f < 0.1, 0, np.where(through, 1 + hole, np.where(north > 45, 3, 4)))
        writer.append(t, q, p, 10.0, state, np.where(f < 0.1, -1, hole), through, np.abs(np.sin(t + np.arange(n))),
                      np.abs(np.cos(t)) * (north > 40), np.full(n, 0.5))
    for i in range(n):
        writer.event(5.0 + i, "cross", uav=i, hole="AB"[i % 2])
    metrics = {"success": True, "n": n, "passed": n, "passage_time_s": 18.5, "min_pair_distance_m": 4.6,
               "collisions": 0, "wall_crashes": 0, "max_hole_occupancy": 1, "per_hole": {"A": 3, "B": 3}}
    if close:
        writer.close(metrics)
    else:
        writer.flush()
    if torn:
        with open(out / "samples.bin", "ab") as fh:
            fh.write(b"\x00" * 17)
        with open(out / "events.jsonl", "a") as fh:
            fh.write('{"t": 99.0, "kind": "cro')
    return out


@pytest.fixture(scope="session")
def sim_record(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from dgf_mav.sim import run_sim

    out = tmp_path_factory.mktemp("sim") / "rec"
    run_sim(load_mission(TWO_HOLES), out_dir=out)
    return out
