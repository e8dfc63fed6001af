"""Flight records: what happened, step by step, written so that a crash loses almost nothing.

Layout of a record directory (the same for ``sim`` and ``fly``)::

    mission.yaml    the resolved mission (every default filled in)
    samples.json    {"format": 1, "n": N, "dtype": [...], "hole_names": [...]}
    samples.bin     one fixed-size binary row per control step (numpy structured dtype below)
    events.jsonl    one JSON object per line: {"t": s, "kind": "...", ...}
    metrics.json    written last; absent if the run was killed
    flight.tlog     (fly only) every MAVLink frame sent and received

Why not npz or Parquet: both are written in one go at the end, so ``kill -9`` would lose the
flight. An append-only file of fixed-size rows is readable up to the last complete row, needs
nothing beyond numpy, and ``np.memmap`` opens hours of flight without loading it.

Row fields (N = vehicles; positions in the mission frame, metres, [north, east]):
``t`` f8 s · ``q`` (N,2) f4 · ``p`` (N,2) f4 m/s · ``alt`` (N,) f4 m above origin ·
``state`` (N,) i1 motion state (0 flock, 1 S1, 2 S2, 3 S3 pass, 4 S4 wait) · ``hole`` (N,) i2
assigned hole index, -1 none · ``through`` (N,) ?1 past the last wall · ``u_alpha``,
``u_beta``, ``u_gamma`` (N,) f4 control-term magnitudes m/s².
"""
from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from dgf_mav.errors import InputError

FORMAT = 1


def sample_dtype(n: int) -> np.dtype:
    return np.dtype(
        [
            ("t", "<f8"),
            ("q", "<f4", (n, 2)),
            ("p", "<f4", (n, 2)),
            ("alt", "<f4", (n,)),
            ("state", "i1", (n,)),
            ("hole", "<i2", (n,)),
            ("through", "?", (n,)),
            ("u_alpha", "<f4", (n,)),
            ("u_beta", "<f4", (n,)),
            ("u_gamma", "<f4", (n,)),
        ]
    )


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def _clean(value: Any) -> Any:
    """Replace non-finite floats by None so metrics.json stays strict JSON."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def write_json(path: Path, data: Any) -> None:
    """Atomic JSON write: readers never see half a metrics.json."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(_clean(data), indent=2, default=_json_default) + "\n")
    os.replace(tmp, path)


class RecordWriter:
    """Appends one row per control step; flushes to the OS every ``flush_every_s`` seconds."""

    def __init__(self, out_dir: str | Path, mission: Any, n: int, *, hole_names: list[str] | None = None,
                 flush_every_s: float = 1.0) -> None:
        self.dir = Path(out_dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.n = n
        self.dtype = sample_dtype(n)
        self._row = np.zeros((), dtype=self.dtype)
        self._flush_every = flush_every_s
        self._last_flush = time.monotonic()
        self.rows = 0
        names = hole_names if hole_names is not None else [h.name for h in mission.holes]
        (self.dir / "mission.yaml").write_text(yaml.safe_dump(mission.model_dump(mode="json"), sort_keys=False))
        write_json(self.dir / "samples.json",
                   {"format": FORMAT, "n": n, "dtype": self.dtype.descr, "hole_names": names})
        self._samples = open(self.dir / "samples.bin", "wb")
        self._events = open(self.dir / "events.jsonl", "w", encoding="utf-8")
        self.closed = False

    def append(self, t: float, q: np.ndarray, p: np.ndarray, alt: np.ndarray | float, state: np.ndarray,
               hole: np.ndarray, through: np.ndarray, u_alpha: np.ndarray, u_beta: np.ndarray,
               u_gamma: np.ndarray) -> None:
        row = self._row
        row["t"] = t
        row["q"] = q
        row["p"] = p
        row["alt"] = alt
        row["state"] = state
        row["hole"] = hole
        row["through"] = through
        row["u_alpha"] = u_alpha
        row["u_beta"] = u_beta
        row["u_gamma"] = u_gamma
        self._samples.write(row.tobytes())
        self.rows += 1
        self._maybe_flush()

    def event(self, t: float, kind: str, **data: Any) -> None:
        self._events.write(json.dumps({"t": round(float(t), 4), "kind": kind, **data}, default=_json_default) + "\n")
        self._maybe_flush()

    def _maybe_flush(self) -> None:
        now = time.monotonic()
        if now - self._last_flush >= self._flush_every:
            self.flush()
            self._last_flush = now

    def flush(self) -> None:
        self._samples.flush()
        self._events.flush()

    def close(self, metrics: dict[str, Any] | None = None) -> None:
        """Flush and close; write metrics.json if given. Safe to call twice."""
        if self.closed:
            return
        self.closed = True
        self._samples.close()
        self._events.close()
        if metrics is not None:
            write_json(self.dir / "metrics.json", metrics)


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
    from dgf_mav.mission import parse_mission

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
                  events=events, metrics=metrics, partial=torn or metrics is None)
