"""How well the predictor predicted, measured in flight: RMS position error per horizon.

Why in flight and not only on the identification script: the model was fitted on steps, but
it is used on DGF's motion (small corrections, hand-overs at holes, a swarm braking together).
Every few cycles the predictor is asked where each moving vehicle will be 0.1-0.5 s after its
latest sample; when telemetry for that instant arrives, the horizontal distance between the
prediction and the measured position is accumulated. Future setpoints are unknown at
prediction time, so the longer horizons include the controller's own later changes: they say
how far ahead the prediction can be trusted.
"""
from __future__ import annotations

from collections import deque

import numpy as np

__all__ = ["PredictionAudit", "HORIZONS"]

HORIZONS = (0.1, 0.2, 0.3, 0.4, 0.5)


class PredictionAudit:
    def __init__(self, every: int = 20, keep: int = 40) -> None:
        self.every = every
        self.keep = keep  # samples of history: 2 s at 20 Hz, the longest horizon plus telemetry age
        self._k = 0
        # Pending batches: (horizon index, target times (N,), predicted q (N,2), still open (N,)).
        self._pending: deque[tuple[int, np.ndarray, np.ndarray, np.ndarray]] = deque(maxlen=64)
        self._ts: np.ndarray | None = None  # (keep, N) sample times
        self._qs: np.ndarray | None = None  # (keep, N, 2) positions
        self.sq = np.zeros(len(HORIZONS))
        self.count = np.zeros(len(HORIZONS), dtype=np.int64)

    def observe(self, predictor, q: np.ndarray, v: np.ndarray, t_sample: np.ndarray, moving: np.ndarray) -> None:
        """Called once per cycle with the cycle's samples; predicts every ``every`` cycles."""
        t_sample = np.asarray(t_sample, dtype=float)
        n = len(t_sample)
        if self._ts is None or self._ts.shape[1] != n:
            self._ts = np.full((self.keep, n), -np.inf)
            self._qs = np.zeros((self.keep, n, 2))
            self._pending.clear()
        self._ts = np.roll(self._ts, -1, axis=0)
        self._qs = np.roll(self._qs, -1, axis=0)
        self._ts[-1] = t_sample
        self._qs[-1] = np.asarray(q, dtype=float)[:, :2]
        self._score()
        self._k += 1
        if self._k % self.every:
            return
        rows = moving & np.isfinite(t_sample)
        if not rows.any():
            return
        # One integration to the longest horizon, snapshots at the others (uniform substeps).
        step = predictor.step
        marks = {int(round(h / step)): [] for h in HORIZONS}
        predictor._integrate(np.array(q, dtype=float), np.array(v, dtype=float), t_sample,
                             np.full(n, max(marks) * step), marks)
        for j, h in enumerate(HORIZONS):
            got = marks[int(round(h / step))]
            if got:
                self._pending.append((j, t_sample + h, got[0][:, :2].copy(), rows.copy()))

    def _score(self) -> None:
        """Score every open prediction whose target instant the telemetry has passed."""
        latest = self._ts[-1]
        still: deque = deque(maxlen=64)
        for j, target, qp, open_ in self._pending:
            due = open_ & np.isfinite(latest) & (latest >= target)
            if due.any():
                q_at = self._measured_at(target, due)
                ok = due & np.isfinite(q_at[:, 0])
                self.sq[j] += float(np.sum((q_at[ok] - qp[ok]) ** 2))
                self.count[j] += int(ok.sum())
                open_ = open_ & ~due
            if open_.any():
                still.append((j, target, qp, open_))
        self._pending = still

    def _measured_at(self, t: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """Measured positions (N,2) at per-vehicle times ``t``, linear between samples (NaN if
        the history does not bracket ``t``)."""
        ts, qs = self._ts, self._qs
        out = np.full((len(t), 2), np.nan)
        after = ts >= t[None, :]  # (keep, N)
        first = np.argmax(after, axis=0)
        ok = rows & after.any(axis=0) & (first > 0)
        cols = np.nonzero(ok)[0]
        i1 = first[cols]
        i0 = i1 - 1
        t0, t1 = ts[i0, cols], ts[i1, cols]
        w = np.clip((t[cols] - t0) / np.maximum(t1 - t0, 1e-9), 0.0, 1.0)
        out[cols] = qs[i0, cols] + w[:, None] * (qs[i1, cols] - qs[i0, cols])
        return out

    def summary(self) -> dict:
        rms = {f"{h:g}": (round(float(np.sqrt(self.sq[j] / self.count[j])), 4) if self.count[j] else None)
               for j, h in enumerate(HORIZONS)}
        return {"rms_m": rms, "samples": {f"{h:g}": int(self.count[j]) for j, h in enumerate(HORIZONS)}}
