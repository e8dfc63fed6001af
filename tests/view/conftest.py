"""Records for the view tests, made by the real simulator once per session (about a second)."""
from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from tests.view.browser import browser  # noqa: F401  (module-scoped fixture, one Chromium per module)

ROOT = Path(__file__).resolve().parents[2]
MISSIONS = ROOT / "missions"


@pytest.fixture(scope="session")
def sim_record(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from dgf_mav.mission import load_mission
    from dgf_mav.sim.runner import run_sim

    out = tmp_path_factory.mktemp("view") / "two_holes"
    run_sim(load_mission(MISSIONS / "two_holes.yaml"), out_dir=out)
    return out


@pytest.fixture
def partial_record(sim_record: Path, tmp_path: Path) -> Path:
    """The same run as if killed mid-flight: no metrics.json and a torn last row."""
    out = tmp_path / "partial"
    shutil.copytree(sim_record, out)
    (out / "metrics.json").unlink()
    data = (out / "samples.bin").read_bytes()
    with open(out / "samples.bin", "wb") as f:
        f.write(data[: len(data) // 2 + 7])
    os.sync()
    return out
