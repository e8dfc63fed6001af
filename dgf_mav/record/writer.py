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

import os
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from dgf_mav.jsonsafe import dumps

FORMAT = 1

__all__ = ["FORMAT", "RecordWriter", "sample_dtype", "write_json"]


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


def write_json(path: Path, data: Any) -> None:
    """Atomic JSON write: readers never see half a metrics.json."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(dumps(data, indent=2) + "\n")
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
        self._events.write(dumps({"t": round(float(t), 4), "kind": kind, **data}) + "\n")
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
