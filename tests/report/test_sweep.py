from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
from PIL import Image

from dgf_mav.cli import main
from dgf_mav.errors import InputError
from dgf_mav.mission import load_mission
from dgf_mav.sim.sweep import Grid, build_grid, parse_seeds, parse_set, parse_values, run_point, sweep
from tests.report.conftest import TWO_HOLES

METRICS = {"success", "n", "passed", "passage_time_s", "min_pair_distance_m", "collisions", "wall_crashes",
           "max_hole_occupancy", "sim_time_s", "steps", "wall_time_s"}


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def assert_png(path: Path) -> None:
    with Image.open(path) as img:
        assert img.format == "PNG" and img.size == (880, 660)


def test_seed_specs() -> None:
    assert parse_seeds("0-4") == [0, 1, 2, 3, 4]
    assert parse_seeds("3,1,1,7-8") == [3, 1, 7, 8]
    for bad in ("", "a", "4-2", "1,,2", "-1", "0-99999"):
        with pytest.raises(InputError):
            parse_seeds(bad)


def test_values_and_set_specs() -> None:
    assert parse_values("10,20.5,10", what="x") == [10, 20.5]
    assert parse_set("game.hole_trigger=8,12") == ("game.hole_trigger", [8, 12])
    for bad in ("10,,20", "ten", "nan", ""):
        with pytest.raises(InputError):
            parse_values(bad, what="x")
    for bad in ("game.hole_trigger", "=1,2", "hole_trigger=1", "game.hole_trigger=x"):
        with pytest.raises(InputError):
            parse_set(bad)


def test_grid_is_the_cross_product_with_seeds_last() -> None:
    mission = load_mission(TWO_HOLES)
    grid = build_grid(mission, decision=[10, 20], counts=[4, 6], sets=[("game.hole_trigger", [8, 12])], seeds=[0, 1])
    points = grid.points
    assert len(points) == 16
    assert points[0] == {"game.decision_distance": 10, "swarm.count": 4, "game.hole_trigger": 8, "seed": 0}
    assert points[1]["seed"] == 1 and len({tuple(p.values()) for p in points}) == 16
    assert grid.swept == ["game.decision_distance", "swarm.count", "game.hole_trigger"]


@pytest.mark.parametrize("sets,fragment", [
    ([("game.no_such_knob", [1])], "no such mission field"),
    ([("game.decision_distance", [-5])], "game.decision_distance"),
    ([("swarm.spawn.seed", [1, 2])], "use --seeds"),
])
def test_grid_rejects_bad_keys_and_values_up_front(sets, fragment) -> None:
    with pytest.raises(InputError) as err:
        build_grid(load_mission(TWO_HOLES), decision=None, counts=None, sets=sets, seeds=None)
    assert fragment in str(err.value)


@pytest.mark.parametrize("args,fragment", [
    (["--set", "game.nope=1,2"], "no such mission field"),
    (["--decision-distance", "10,abc"], "'abc' is not a number"),
    (["--seeds", "0-x"], "--seeds"),
    (["--n", "4,2.5"], "--n"),
    (["--workers", "0"], "--workers"),
])
def test_cli_bad_input_is_one_line_and_exit_2(tmp_path: Path, capsys, args, fragment) -> None:
    with pytest.raises(SystemExit) as exc:  # argparse-level errors exit from the parser
        code = main(["sweep", str(TWO_HOLES), "--out", str(tmp_path / "o"), *args])
        raise SystemExit(code)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert fragment in err and len(err.splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_cli_sweep_writes_one_row_per_grid_point(tmp_path: Path, capsys) -> None:
    out = tmp_path / "sweep"
    code = main(["sweep", str(TWO_HOLES), "--decision-distance", "20,40", "--n", "4,6", "--seeds", "0-1",
                 "--duration", "15", "--workers", "2", "--out", str(out)])
    assert code == 0
    printed = capsys.readouterr().out.splitlines()
    assert printed[-3:] == [str(out / "sweep.csv"), str(out / "sweep.json"), str(out / "passage_time.png")]
    rows = read_csv(out / "sweep.csv")
    assert len(rows) == 8
    grid = {(r["game.decision_distance"], r["swarm.count"], r["seed"]) for r in rows}
    assert grid == {(d, n, s) for d in ("20", "40") for n in ("4", "6") for s in ("0", "1")}
    assert METRICS <= set(rows[0]) and list(rows[0])[:3] == ["game.decision_distance", "swarm.count", "seed"]
    assert all(r["error"] == "" for r in rows)
    assert all(r["n"] == r["swarm.count"] for r in rows)  # the override reached the sim
    assert {float(r["sim_time_s"]) for r in rows} == {15.0}  # --duration reached the sim
    data = json.loads((out / "sweep.json").read_text())
    assert data["axes"] == ["game.decision_distance", "swarm.count"] and len(data["rows"]) == 8
    assert_png(out / "passage_time.png")


def test_a_failing_run_becomes_a_row_with_an_error(tmp_path: Path) -> None:
    mission = load_mission(TWO_HOLES)
    grid = Grid(axes={"game.decision_distance": [20, -5]}, seeds=[0])  # -5 slipped past the checks
    result = sweep(mission, grid, tmp_path, duration=5.0, workers=2)
    by_d = {r["game.decision_distance"]: r for r in result.rows}
    assert by_d[20]["error"] is None and by_d[20]["steps"] > 0
    assert by_d[-5]["success"] is False and "MissionError" in by_d[-5]["error"]
    assert result.failed == 1
    assert [r["error"] != "" for r in read_csv(result.csv)] == [False, True]


def test_run_point_keeps_a_record_when_asked(tmp_path: Path) -> None:
    mission = load_mission(TWO_HOLES)
    row = run_point(mission.model_dump(mode="json"), {"swarm.count": 3, "seed": 2}, "flocking", 3.0,
                    str(tmp_path / "rec"))
    assert row["error"] is None and row["n"] == 3 and row["seed"] == 2 and row["algo"] == "flocking"
    assert (tmp_path / "rec" / "metrics.json").is_file()


def test_sweep_on_a_local_dask_cluster(tmp_path: Path, capsys) -> None:
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) \
            as cluster:
        code = main(["sweep", str(TWO_HOLES), "--decision-distance", "20,40", "--seeds", "0,1", "--duration", "10",
                     "--scheduler", cluster.scheduler_address, "--out", str(tmp_path)])
    assert code == 0
    rows = read_csv(tmp_path / "sweep.csv")
    assert [(r["game.decision_distance"], r["seed"]) for r in rows] == [("20", "0"), ("20", "1"), ("40", "0"),
                                                                        ("40", "1")]
    assert all(r["error"] == "" and int(r["steps"]) > 0 for r in rows)
    assert "on tcp://" in capsys.readouterr().err


def test_unreachable_scheduler_is_an_input_error(tmp_path: Path, capsys) -> None:
    from tests.mqtt.conftest import free_port

    code = main(["sweep", str(TWO_HOLES), "--seeds", "0", "--duration", "2",
                 "--scheduler", f"tcp://127.0.0.1:{free_port()}", "--out", str(tmp_path)])
    assert code == 2
    assert "cannot reach the Dask scheduler" in capsys.readouterr().err
