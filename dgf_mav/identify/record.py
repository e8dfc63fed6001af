"""The raw identification record: setpoints sent and velocities measured, on one time base.

Why two tables and not one: setpoints go out at the script rate (20 Hz) and telemetry comes in
at the vehicle's rate (PX4 50 Hz, ArduCopter what we asked); resampling either onto the other
would smear the delay we want to measure. Both are kept as sent/sampled, in mission seconds
on our clock (the telemetry at its estimated sample time), in one CSV file each so any tool
can read them back. Where the vehicle is a simulator that streams its true state (PX4 SIH,
ArduPilot SITL, a mock with an estimator error), that velocity is kept too, at its arrival
time: PX4 SIH's estimated velocity is off its truth by 0.13-0.29 m/s for seconds at a time,
which moves a threshold such as "below 0.2 m/s" on a slow tail by seconds.
"""
from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["Recorder", "IdRecord", "TRUTH_COLS", "load_record"]

SP_COLS = ("t", "vn", "ve", "vd", "an", "ae", "ad", "segment")
MEAS_COLS = ("t", "n", "e", "d", "vn", "ve", "vd")
TRUTH_COLS = ("t", "vn", "ve", "vd")


@dataclass
class IdRecord:
    """``sp``: (M, 8) rows of SP_COLS; ``meas``: (K, 7) rows of MEAS_COLS; ``labels``: segment
    names; ``truth``: (J, 4) rows of TRUTH_COLS, empty where the vehicle sends no truth."""

    sp: np.ndarray
    meas: np.ndarray
    labels: list[str] = field(default_factory=list)
    sysid: int = 0
    autopilot: str = ""
    truth: np.ndarray = field(default_factory=lambda: np.empty((0, len(TRUTH_COLS))))

    def velocity(self, source: str = "estimate") -> tuple[np.ndarray, np.ndarray]:
        """(times, velocities (K, 3)) of ``source``: ``estimate`` (the telemetry), ``truth``, or
        ``best`` (truth where the record has it, else the estimate)."""
        if source == "best":
            source = "truth" if len(self.truth) else "estimate"
        if source == "truth":
            return self.truth[:, 0], self.truth[:, 1:4]
        if source != "estimate":
            raise ValueError(f"unknown velocity source {source!r} (estimate, truth, best)")
        return self.meas[:, 0], self.meas[:, 4:7]

    def setpoint_at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Zero-order hold of the setpoints (velocity, acceleration) at times ``t``: what the vehicle held."""
        idx = np.searchsorted(self.sp[:, 0], t, side="right") - 1
        known = idx >= 0
        j = np.maximum(idx, 0)
        v = np.where(known[:, None], self.sp[j, 1:4], 0.0)
        a = np.where(known[:, None], self.sp[j, 4:7], 0.0)
        return v, a

    def save(self, directory: Path, stem: str) -> list[Path]:
        directory.mkdir(parents=True, exist_ok=True)
        paths = [directory / f"{stem}-setpoints.csv", directory / f"{stem}-telemetry.csv"]
        tables = [(paths[0], SP_COLS, self.sp), (paths[1], MEAS_COLS, self.meas)]
        if len(self.truth):
            paths.append(directory / f"{stem}-truth.csv")
            tables.append((paths[2], TRUTH_COLS, self.truth))
        for path, cols, rows in tables:
            with path.open("w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(cols)
                for row in rows:
                    w.writerow([f"{x:.4f}" for x in row])
        (directory / f"{stem}-segments.txt").write_text(
            f"# sysid {self.sysid} autopilot {self.autopilot}\n" + "\n".join(self.labels) + "\n")
        return paths


class Recorder:
    """Appends setpoints and fresh telemetry samples for one vehicle."""

    def __init__(self, sysid: int = 0, autopilot: str = "", labels: list[str] | None = None) -> None:
        self._sp: list[tuple[float, ...]] = []
        self._meas: list[tuple[float, ...]] = []
        self._truth: list[tuple[float, ...]] = []
        self._last_t = -np.inf
        self.sysid = sysid
        self.autopilot = autopilot
        self.labels = labels or []

    def setpoint(self, t: float, v: np.ndarray, a: np.ndarray, segment: int) -> None:
        self._sp.append((t, *map(float, v), *map(float, a), float(segment)))

    def sample(self, t: float, pos: np.ndarray, vel: np.ndarray) -> None:
        """One telemetry sample; repeats of the last one (no new datagram) are skipped."""
        if t <= self._last_t:
            return
        self._last_t = t
        self._meas.append((t, *map(float, pos), *map(float, vel)))

    def truth(self, t: float, vel: np.ndarray | tuple[float, float, float]) -> None:
        """One true velocity of the simulator, at its arrival time."""
        self._truth.append((t, *map(float, vel)))

    def result(self) -> IdRecord:
        sp = np.array(self._sp, dtype=float).reshape(-1, len(SP_COLS))
        meas = np.array(self._meas, dtype=float).reshape(-1, len(MEAS_COLS))
        truth = np.array(self._truth, dtype=float).reshape(-1, len(TRUTH_COLS))
        return IdRecord(sp, meas, list(self.labels), self.sysid, self.autopilot, truth)


def load_record(directory: Path, stem: str) -> IdRecord:
    """Read a record written by :meth:`IdRecord.save`."""
    def table(path: Path, cols: tuple[str, ...]) -> np.ndarray:
        with path.open(newline="") as fh:
            rows = list(csv.reader(fh))
        if not rows or tuple(rows[0]) != cols:
            raise ValueError(f"{path}: not an identification table (header {rows[0] if rows else 'missing'})")
        return np.array([[float(x) for x in r] for r in rows[1:]], dtype=float).reshape(-1, len(cols))

    sp = table(directory / f"{stem}-setpoints.csv", SP_COLS)
    meas = table(directory / f"{stem}-telemetry.csv", MEAS_COLS)
    truth_path = directory / f"{stem}-truth.csv"
    truth = table(truth_path, TRUTH_COLS) if truth_path.exists() else np.empty((0, len(TRUTH_COLS)))
    seg_path = directory / f"{stem}-segments.txt"
    lines = seg_path.read_text().splitlines() if seg_path.exists() else []
    head = lines[0].split() if lines and lines[0].startswith("#") else []
    sysid = int(head[2]) if len(head) > 2 and head[2].isdigit() else 0
    autopilot = head[4] if len(head) > 4 else ""
    return IdRecord(sp, meas, [ln for ln in lines if not ln.startswith("#")], sysid, autopilot, truth)
