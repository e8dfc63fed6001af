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
    def __init__(self, every: int = 10) -> None:
        self.every = every
        self._k = 0
        self._pending: deque[tuple[float, int, np.ndarray, np.ndarray]] = deque()  # (target t, horizon idx, rows, q)
        self._hist: deque[tuple[np.ndarray, np.ndarray]] = deque(maxlen=40)  # 2 s at 20 Hz: the longest horizon plus telemetry age  # (sample_t (N,), q (N,2))
        self.sq = np.zeros(len(HORIZONS))
        self.count = np.zeros(len(HORIZONS), dtype=np.int64)

    def observe(self, predictor, q: np.ndarray, v: np.ndarray, t_sample: np.ndarray, moving: np.ndarray) -> None:
        """Called once per cycle with the cycle's samples; predicts every ``every`` cycles."""
        t_sample = np.asarray(t_sample, dtype=float)
        self._hist.append((t_sample.copy(), np.asarray(q, dtype=float)[:, :2].copy()))
        self._score()
        self._k += 1
        if self._k % self.every or not hasattr(predictor, "_integrate"):
            return
        rows = np.nonzero(moving & np.isfinite(t_sample))[0]
        if len(rows) == 0:
            return
        for j, h in enumerate(HORIZONS):
            hh = np.full(len(q), h)
            qp, _, _, _ = predictor._integrate(np.array(q, dtype=float), np.array(v, dtype=float), t_sample, hh)
            for i in rows:
                self._pending.append((float(t_sample[i] + h), j, np.array([i]), qp[i, :2].copy()))

    def _score(self) -> None:
        if not self._hist:
            return
        latest = self._hist[-1][0]
        keep: deque = deque()
        while self._pending:
            t, j, rows, qp = self._pending.popleft()
            i = int(rows[0])
            if not np.isfinite(latest[i]) or latest[i] < t:
                if len(keep) < 20_000:  # a vehicle gone silent must not grow this without bound
                    keep.append((t, j, rows, qp))
                continue
            q_at = self._measured_at(i, t)
            if q_at is not None:
                self.sq[j] += float(np.sum((q_at - qp) ** 2))
                self.count[j] += 1
        self._pending = keep

    def _measured_at(self, i: int, t: float) -> np.ndarray | None:
        before = after = None
        for ts, q in self._hist:
            if ts[i] <= t:
                before = (ts[i], q[i])
            elif after is None:
                after = (ts[i], q[i])
        if before is None or after is None:
            return None
        (t0, q0), (t1, q1) = before, after
        w = (t - t0) / max(t1 - t0, 1e-9)
        return q0 + w * (q1 - q0)

    def summary(self) -> dict:
        rms = {f"{h:g}": (round(float(np.sqrt(self.sq[j] / self.count[j])), 4) if self.count[j] else None)
               for j, h in enumerate(HORIZONS)}
        return {"rms_m": rms, "samples": {f"{h:g}": int(self.count[j]) for j, h in enumerate(HORIZONS)}}
