"""`dgf-mav sim` as a user runs it: a subprocess, exit codes, files, one-line errors."""
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def dgf(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "dgf_mav.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd or ROOT, timeout=240)


def test_sim_writes_metrics_and_record(tmp_path):
    out = tmp_path / "run"
    res = dgf("sim", ROOT / "missions" / "two_holes.yaml", "--out", out, "--seed", 1)
    assert res.returncode == 0, res.stderr
    assert "SUCCESS" in res.stdout and "8/8 through" in res.stdout
    metrics = json.loads((out / "metrics.json").read_text())
    for key in ("success", "n", "passed", "passage_time_s", "min_pair_distance_m", "collisions", "wall_crashes",
                "max_hole_occupancy", "per_hole", "sim_time_s", "steps", "wall_time_s"):
        assert key in metrics
    assert metrics["success"] is True and metrics["n"] == 8
    assert (out / "samples.bin").stat().st_size > 0
    kinds = {json.loads(line)["kind"] for line in (out / "events.jsonl").read_text().splitlines()}
    assert {"decision", "assign", "grant", "cross"} <= kinds


def test_flocking_baseline_exits_1(tmp_path):
    res = dgf("sim", ROOT / "missions" / "two_holes.yaml", "--algo", "flocking", "--duration", 60, "--out", tmp_path)
    assert res.returncode == 1
    assert "FAILED" in res.stdout


def test_default_out_dir_is_under_runs(tmp_path):
    res = dgf("sim", ROOT / "missions" / "two_holes.yaml", "--duration", 5, "--quiet", cwd=tmp_path)
    assert res.returncode == 1  # 5 s is not enough to pass, but the run and record happen
    runs = list((tmp_path / "runs").glob("two_holes-*"))
    assert len(runs) == 1 and (runs[0] / "metrics.json").exists()


def test_bad_input_is_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nwalls: []\ntargets: {}\n")
    for args in (["sim", tmp_path / "missing.yaml"], ["sim", bad], ["sim", ROOT / "missions" / "two_holes.yaml", "--n", "0"],
                 ["sim", ROOT / "missions" / "two_holes.yaml", "--algo", "magic"]):
        res = dgf(*args)
        assert res.returncode == 2, (args, res.stderr)
        lines = [line for line in res.stderr.splitlines() if line.strip()]
        assert lines and "Traceback" not in res.stderr
        assert len(lines) <= 2  # argparse prints usage + error; ours print one line
