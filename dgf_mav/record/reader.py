"""Reading a flight record back, tolerating what ``kill -9`` leaves behind (a torn last row or line)."""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from dgf_mav.errors import InputError
from dgf_mav.record.truth import read_truth
from dgf_mav.record.writer import sample_dtype

__all__ = ["Record", "read_record"]


@dataclass
class Record:
    """A record read back: arrays indexed [step, vehicle, ...]."""

    dir: Path
    mission: Any
    hole_names: list[str]
    samples: np.ndarray
    events: list[dict[str, Any]]
    metrics: dict[str, Any] | None
    partial: bool  # no metrics.json, or a torn last row: the run did not close cleanly
    truth: np.ndarray | None = None  # simulator truth rows (SITL flights), see dgf_mav.record.truth

    def __getattr__(self, name: str) -> np.ndarray:
        samples = self.__dict__.get("samples")
        if samples is not None and samples.dtype.names and name in samples.dtype.names:
            return samples[name]
        raise AttributeError(name)

    @property
    def n(self) -> int:
        return int(self.samples.dtype["q"].shape[0])


def read_record(path: str | Path) -> Record:
    """Open a record directory, tolerating a torn last row or event line (after ``kill -9``)."""
    from dgf_mav.mission.schema import parse_mission  # late: mission imports link, record must not

    root = Path(path)
    meta_path = root / "samples.json"
    if not meta_path.is_file():
        raise InputError(f"{root}: not a dgf-mav record (no samples.json)")
    meta = json.loads(meta_path.read_text())
    n = int(meta["n"])
    dtype = sample_dtype(n)
    raw = (root / "samples.bin").read_bytes() if (root / "samples.bin").exists() else b""
    rows = len(raw) // dtype.itemsize
    torn = len(raw) % dtype.itemsize != 0
    samples = np.frombuffer(raw[: rows * dtype.itemsize], dtype=dtype)
    events: list[dict[str, Any]] = []
    events_path = root / "events.jsonl"
    if events_path.exists():
        for line in events_path.read_text(encoding="utf-8", errors="replace").splitlines():
            try:
                events.append(json.loads(line))
            except json.JSONDecodeError:
                torn = True
    metrics_path = root / "metrics.json"
    metrics = json.loads(metrics_path.read_text()) if metrics_path.exists() else None
    mission = parse_mission(yaml.safe_load((root / "mission.yaml").read_text()), source=str(root / "mission.yaml"))
    return Record(dir=root, mission=mission, hole_names=list(meta.get("hole_names", [])), samples=samples,
                  events=events, metrics=metrics, partial=torn or metrics is None, truth=read_truth(root, n))
