"""Records are readable after a clean close and after being cut off mid-row."""
import json
from pathlib import Path

import numpy as np

from dgf_mav.mission import load_mission
from dgf_mav.record import RecordWriter, read_record

ROOT = Path(__file__).resolve().parents[1]


def write_rows(path, rows, close=True):
    mission = load_mission(ROOT / "missions" / "two_holes.yaml")
    writer = RecordWriter(path, mission, 8)
    z = np.zeros(8)
    for k in range(rows):
        q = np.full((8, 2), float(k))
        writer.append(k * 0.05, q, q * 0, 10.0, z.astype(np.int8), z.astype(np.int16) - 1, z.astype(bool), z, z, z)
        writer.event(k * 0.05, "tick", k=k)
    if close:
        writer.close({"success": True, "n": 8})
    else:
        writer.flush()
    return writer


def test_round_trip(tmp_path):
    write_rows(tmp_path, 5)
    rec = read_record(tmp_path)
    assert rec.n == 8 and len(rec.t) == 5 and not rec.partial
    assert rec.q[4, 3].tolist() == [4.0, 4.0]
    assert rec.hole[0].tolist() == [-1] * 8
    assert [e["k"] for e in rec.events] == [0, 1, 2, 3, 4]
    assert rec.metrics == {"success": True, "n": 8}
    assert rec.hole_names == ["A", "B"]


def test_torn_record_is_readable(tmp_path):
    write_rows(tmp_path, 7, close=False)
    with open(tmp_path / "samples.bin", "ab") as f:
        f.write(b"\x00" * 17)  # half a row, as after kill -9 mid-write
    with open(tmp_path / "events.jsonl", "a") as f:
        f.write('{"t": 1.0, "kind": "to')
    rec = read_record(tmp_path)
    assert len(rec.t) == 7 and rec.partial and rec.metrics is None
    assert len(rec.events) == 7


def test_metrics_json_is_strict_json(tmp_path):
    w = write_rows(tmp_path, 1, close=False)
    w.close({"x": float("nan"), "y": [float("inf"), 1.0]})
    assert json.loads((tmp_path / "metrics.json").read_text()) == {"x": None, "y": [None, 1.0]}
