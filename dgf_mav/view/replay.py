"""A record played back as the frames a live flight would have pushed.

Any record works, ``sim`` or ``fly``, complete or cut short: rows are read up to the last whole
one and the page is told the record is partial. What a record does not hold (link health,
loop figures) is simply absent from the frame, and the page shows a dash for it.
"""
from __future__ import annotations

import bisect
from pathlib import Path
from typing import Any

import numpy as np

from dgf_mav.record import Record, read_record
from dgf_mav.view.scene import passage, scene

__all__ = ["ReplaySource"]

EXCLUDING = ("stale", "failsafe")


class ReplaySource:
    """Frames of one record at any time ``t`` (mission seconds), read once into memory."""

    def __init__(self, record: Record | str | Path) -> None:
        self.record = record if isinstance(record, Record) else read_record(record)
        rec = self.record
        self.t = np.asarray(rec.t, dtype=np.float64)
        self.q = np.asarray(rec.q, dtype=np.float64)
        self.p = np.asarray(rec.p, dtype=np.float64)
        self.alt = np.asarray(rec.alt, dtype=np.float64)
        self.state = np.asarray(rec.state)
        self.hole = np.asarray(rec.hole)
        self.through = np.asarray(rec.through)
        self.hole_names = rec.hole_names or [h.name for h in rec.mission.holes]
        self.scene = scene(rec.mission, self.hole_names)
        fence = next((e.get("fence") for e in rec.events if e.get("kind") == "envelope" and e.get("fence")), None)
        if fence:
            self.scene["fence"] = fence  # the fence the flight actually enforced
        self.events = sorted((e for e in rec.events if isinstance(e.get("t"), (int, float))), key=lambda e: e["t"])
        self._event_t = [float(e["t"]) for e in self.events]
        self._exclusions = [(float(e["t"]), int(e["uav"]), str(e.get("reason") or e["kind"])) for e in self.events
                            if e.get("kind") in EXCLUDING and e.get("excluded") and isinstance(e.get("uav"), int)]

    @property
    def n(self) -> int:
        return self.record.n

    @property
    def rows(self) -> int:
        return len(self.t)

    def info(self) -> dict[str, Any]:
        m = self.record.metrics
        return {"mode": "replay", "mission": self.record.mission.name, "n": self.n, "rows": self.rows,
                "t0": float(self.t[0]) if self.rows else 0.0, "t1": float(self.t[-1]) if self.rows else 0.0,
                "partial": self.record.partial, "metrics": m, "record": str(self.record.dir)}

    def row_at(self, t: float) -> int:
        """The last row at or before ``t`` (the first row for earlier times)."""
        k = int(np.searchsorted(self.t, t, side="right")) - 1
        return min(max(k, 0), self.rows - 1)

    def frame(self, t: float, *, trail_s: float = 8.0, trail_step_s: float = 0.5) -> dict[str, Any]:
        if not self.rows:
            return {"t": 0.0, "phase": "empty", "paused": False, "n": self.n, "vehicles": [], "holes": self.hole_names,
                    "passage": passage({}, self.scene["holes"]), "trail": [], "row": -1}
        k = self.row_at(t)
        tk = float(self.t[k])
        excluded: dict[int, str] = {}
        for te, uav, reason in self._exclusions:
            if te > tk:
                break
            excluded.setdefault(uav, reason)
        names = self.hole_names
        vehicles = []
        for i in range(self.n):
            h = int(self.hole[k, i])
            vehicles.append({
                "id": i, "q": [round(float(self.q[k, i, 0]), 3), round(float(self.q[k, i, 1]), 3)],
                "alt": round(float(self.alt[k, i]), 3),
                "p": [round(float(self.p[k, i, 0]), 3), round(float(self.p[k, i, 1]), 3)],
                "state": int(self.state[k, i]), "hole": names[h] if 0 <= h < len(names) else None,
                "passed": bool(self.through[k, i]), "active": i not in excluded, "excluded": excluded.get(i)})
        last = k == self.rows - 1
        frame: dict[str, Any] = {
            "t": round(tk, 3), "row": k, "n": self.n, "holes": names, "vehicles": vehicles, "paused": False,
            "phase": ("ended" if self.record.metrics is not None else "record ends") if last else "dgf"}
        frame["passage"] = passage(frame, self.scene["holes"])
        frame["trail"] = self._trail(k, trail_s, trail_step_s)
        return frame

    def _trail(self, k: int, trail_s: float, step_s: float) -> list[list[list[float]]]:
        """Per vehicle, positions over the last ``trail_s`` seconds, oldest first, ``step_s`` apart."""
        if trail_s <= 0:
            return []
        first = int(np.searchsorted(self.t, self.t[k] - trail_s, side="left"))
        dt = float(np.median(np.diff(self.t[: min(self.rows, 50)]))) if self.rows > 1 else 1.0
        stride = max(1, int(round(step_s / max(dt, 1e-6))))
        rows = list(range(k, first - 1, -stride))[::-1]
        pts = np.round(self.q[rows], 2)  # (R, N, 2)
        return np.transpose(pts, (1, 0, 2)).tolist()

    def events_until(self, t: float, limit: int = 200) -> list[dict[str, Any]]:
        k = bisect.bisect_right(self._event_t, t)
        return self.events[max(0, k - limit):k]
