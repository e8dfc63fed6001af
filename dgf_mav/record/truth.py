"""The simulator-truth track of a SITL flight: ``truth.bin``, beside the estimated ``samples.bin``.

One fixed-size row per control step, written only when the autopilots stream their true
state (see :mod:`dgf_mav.link.truth`); a record of a real or mock flight simply has no
``truth.bin``. A separate file rather than more columns in ``samples.bin`` keeps every
existing reader, report and viewer of the samples unchanged, and it is append-only in the
same way, so ``kill -9`` loses at most the torn last row.

Row fields (N = vehicles; mission frame, metres): ``t`` f8 mission s (the same ``t`` as the
sample row of that step) · ``q`` (N,2) f4 [north, east] · ``p`` (N,2) f4 m/s · ``alt`` (N,) f4
m above the mission origin · ``age`` (N,) f4 s since that vehicle's truth arrived (NaN: none yet).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["TRUTH_FILE", "TruthWriter", "read_truth", "truth_dtype"]

TRUTH_FILE = "truth.bin"


def truth_dtype(n: int) -> np.dtype:
    return np.dtype([("t", "<f8"), ("q", "<f4", (n, 2)), ("p", "<f4", (n, 2)), ("alt", "<f4", (n,)),
                     ("age", "<f4", (n,))])


class TruthWriter:
    """Appends truth rows; the caller flushes it with the record (it shares the record's pace)."""

    def __init__(self, out_dir: str | Path, n: int) -> None:
        self.path = Path(out_dir) / TRUTH_FILE
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._row = np.zeros((), dtype=truth_dtype(n))
        self._file = open(self.path, "wb")
        self.rows = 0
        self.closed = False

    def append(self, t: float, ned: np.ndarray, vel: np.ndarray, age: np.ndarray) -> None:
        if self.closed:
            return
        row = self._row
        row["t"] = t
        row["q"] = ned[:, :2]
        row["p"] = vel[:, :2]
        row["alt"] = -ned[:, 2]
        row["age"] = age
        self._file.write(row.tobytes())
        self.rows += 1
        if self.rows % 20 == 0:
            self._file.flush()

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self._file.close()


def read_truth(root: str | Path, n: int) -> np.ndarray | None:
    """The truth rows of a record (complete rows only), or ``None`` if it has none."""
    path = Path(root) / TRUTH_FILE
    if not path.is_file():
        return None
    dtype = truth_dtype(n)
    raw = path.read_bytes()
    rows = len(raw) // dtype.itemsize
    return np.frombuffer(raw[: rows * dtype.itemsize], dtype=dtype)
