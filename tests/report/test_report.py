from __future__ import annotations

import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from dgf_mav.cli import main
from dgf_mav.record import read_record
from dgf_mav.analysis.report import FIGURES, write_report
from dgf_mav.analysis.report.data import decimate, headline, make_view, nearest_distances
from dgf_mav.analysis.report.figures import snapshot_moments, snapshot_rows
from tests.report.conftest import ROOT, synthetic_record

ROOT_MISSIONS = ROOT / "missions"

# figsize (inches) x 110 dpi: a change here is a change users see
# Snapshots use one row of four panels when the map is tall (the paper's geometry), else 2×2.
# Trajectories take the map's shape (tall here: the paper's geometry), checked in its own test.
SIZES = {"trajectories": None, "snapshots": {(1320, 990), (1540, 715)}, "speeds": (1100, 880), "controls": (1100, 880),
         "distances": (1100, 880), "holes": (1210, 935)}


def assert_real_png(path: Path, size: tuple[int, int] | set[tuple[int, int]] | None) -> None:
    with Image.open(path) as img:
        assert img.format == "PNG"
        assert size is None or img.size in (size if isinstance(size, set) else {size})
        pixels = np.asarray(img.convert("RGB"))
    packed = pixels.astype(np.uint32)
    colours = np.unique((packed[..., 0] << 16) | (packed[..., 1] << 8) | packed[..., 2])
    assert len(colours) > 50, f"{path.name} looks blank"
    assert (pixels < 100).all(axis=2).mean() > 0.001, f"{path.name} has almost no dark ink (no lines or text)"


def test_png_report_of_a_real_sim_record(sim_record: Path, tmp_path: Path) -> None:
    paths = write_report(sim_record, out_dir=tmp_path)
    assert [p.name for p in paths][: len(FIGURES)] == [f"{name}.png" for name in FIGURES]
    assert [p.name for p in paths[len(FIGURES):]] in (["animation.gif"], ["animation.gif", "animation.mp4"])
    for path in paths[: len(FIGURES)]:
        assert_real_png(path, SIZES[path.stem])


def test_report_defaults_to_a_report_folder_inside_the_record(tmp_path: Path) -> None:
    rec = synthetic_record(tmp_path / "rec")
    paths = write_report(rec, animation=False)
    assert all(p.parent == rec / "report" and p.exists() for p in paths)


@pytest.mark.parametrize("fmt", ["svg", "pdf"])
def test_vector_formats_are_valid_files(tmp_path: Path, fmt: str) -> None:
    rec = synthetic_record(tmp_path / "rec")
    paths = write_report(rec, fmt=fmt, out_dir=tmp_path / "out", animation=False)
    assert len(paths) == len(FIGURES)
    for path in paths:
        data = path.read_bytes()
        if fmt == "pdf":
            assert data.startswith(b"%PDF-") and data.rstrip().endswith(b"%%EOF")
        else:
            root = ET.fromstring(data)
            assert root.tag.endswith("svg")
            assert len(list(root.iter())) > 100


def test_partial_record_without_metrics_and_with_a_torn_row(tmp_path: Path) -> None:
    rec = synthetic_record(tmp_path / "rec", close=False, torn=True)
    record = read_record(rec)
    assert record.partial and record.metrics is None
    assert "PARTIAL" in headline(record)
    for path in write_report(rec, out_dir=tmp_path / "out"):
        if path.suffix == ".png":
            assert_real_png(path, SIZES[path.stem])
    assert (tmp_path / "out" / "animation.gif").is_file()


def test_hundreds_of_vehicles_and_a_long_record_are_decimated(tmp_path: Path) -> None:
    rec = synthetic_record(tmp_path / "rec", n=300, rows=4000)
    view = make_view(read_record(rec), max_points=800)
    assert view.q.shape == (800, 300, 2)
    assert view.t[0] == 0.0 and view.t[-1] == pytest.approx(3999 * 0.05)
    paths = write_report(rec, out_dir=tmp_path / "out", max_points=800, animation=False)
    assert_real_png(paths[0], SIZES["trajectories"])


def test_decimate_keeps_ends_and_never_exceeds_the_budget() -> None:
    assert list(decimate(5, 10)) == [0, 1, 2, 3, 4]
    idx = decimate(100_001, 1000)
    assert idx[0] == 0 and idx[-1] == 100_000 and len(idx) <= 1000 and np.all(np.diff(idx) > 0)


def test_nearest_distances_match_brute_force_and_skip_unknown_positions() -> None:
    rng = np.random.default_rng(0)
    q = rng.uniform(0, 50, (3, 40, 2))
    q[1, 5] = np.nan
    got = nearest_distances(q)
    for k in range(3):
        ok = np.isfinite(q[k]).all(axis=1)
        pts = q[k][ok]
        d = np.linalg.norm(pts[:, None] - pts[None], axis=2)
        np.fill_diagonal(d, np.inf)
        assert np.allclose(got[k, ok], d.min(axis=1))
    assert np.isnan(got[1, 5])


def test_snapshots_are_taken_at_start_decision_mid_passage_and_end(sim_record: Path) -> None:
    record = read_record(sim_record)
    view = make_view(record)
    rows = snapshot_rows(view)
    decision = next(e["t"] for e in record.events if e["kind"] == "decision")
    assert rows[0] == 0 and rows[-1] == len(view.t) - 1
    assert abs(view.t[rows[1]] - decision) < 0.5
    assert view.t[rows[1]] < view.t[rows[2]] < view.t[rows[3]]


def test_cli_prints_the_written_paths(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rec = synthetic_record(tmp_path / "rec")
    assert main(["report", str(rec), "--format", "svg", "--out", str(tmp_path / "figs"), "--no-animation"]) == 0
    printed = capsys.readouterr().out.split()
    assert printed == [str(tmp_path / "figs" / f"{name}.svg") for name in FIGURES]
    assert all(Path(p).is_file() for p in printed)


def test_cli_rejects_a_directory_that_is_not_a_record(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "not a dgf-mav record" in err and "\n" not in err


def test_cli_rejects_a_record_with_no_rows(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rec = synthetic_record(tmp_path / "rec", rows=1)
    (rec / "samples.bin").write_bytes(b"")
    assert main(["report", str(rec)]) == 2
    assert "no samples" in capsys.readouterr().err


def _ink_columns_and_rows(path: Path) -> tuple[float, float]:
    """Fractions of the image's columns and rows that hold any non-white pixel."""
    with Image.open(path) as img:
        pixels = np.asarray(img.convert("L"))
    ink = pixels < 245
    return float(ink.any(axis=0).mean()), float(ink.any(axis=1).mean())


def test_trajectories_take_the_shape_of_a_tall_map_instead_of_half_a_white_page(sim_record: Path,
                                                                                 tmp_path: Path) -> None:
    path = write_report(sim_record, out_dir=tmp_path, animation=False)[0]
    with Image.open(path) as img:
        width, height = img.size
    assert height > width  # the paper's map is about twice as tall as wide
    cols, rows = _ink_columns_and_rows(path)
    assert cols > 0.85 and rows > 0.85, (cols, rows)


def test_snapshots_are_four_different_moments_when_the_decision_is_at_the_start(tmp_path: Path) -> None:
    from dgf_mav.mission import load_mission
    from dgf_mav.sim import run_sim

    mission = load_mission(ROOT_MISSIONS / "two_holes.yaml").with_overrides(**{"game.decision_distance": 80.0})
    run_sim(mission, out_dir=tmp_path / "rec", duration=60.0)
    record = read_record(tmp_path / "rec")
    assert next(e["t"] for e in record.events if e["kind"] == "decision") == 0.0  # decided at the start
    view = make_view(record)
    moments = snapshot_moments(view)
    times = [float(view.t[row]) for row, _ in moments]
    assert len(moments) == 4 and times == sorted(times) and len(set(times)) == 4
    first_grant = next(e["t"] for e in record.events if e["kind"] == "grant")
    assert moments[1][1] == "first passage right" and abs(times[1] - first_grant) < 0.5


def test_animation_gif_shows_the_swarm_moving_and_changing_state(sim_record: Path, tmp_path: Path) -> None:
    from dgf_mav.analysis.report.animation import write_animation

    view = make_view(read_record(sim_record))
    paths = write_animation(view, tmp_path, max_frames=40)
    assert paths[0] == tmp_path / "animation.gif"
    if shutil.which("ffmpeg"):  # MP4 only where ffmpeg is installed
        assert paths[1] == tmp_path / "animation.mp4" and paths[1].read_bytes()[4:8] == b"ftyp"
    else:
        assert len(paths) == 1
    with Image.open(paths[0]) as gif:
        assert gif.n_frames == 40
        frames = []
        for k in (0, 20, 39):
            gif.seek(k)
            frames.append(np.asarray(gif.convert("RGB")).astype(np.int16))
    assert all(np.abs(a - b).sum(axis=2).astype(bool).mean() > 0.001 for a, b in zip(frames, frames[1:]))
    # S3 green (passing) is only in the legend at the start; during the passage UAVs wear it
    green = [((np.abs(f - [0x2C, 0xA0, 0x2C]).sum(axis=2)) < 30).sum() for f in frames]
    assert max(green[1:]) > green[0] + 20, green
