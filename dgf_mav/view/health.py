"""Link health for the page: datagram loss per vehicle and the loop's own figures.

Loss is measured the way QGroundControl and MAVProxy do it, from the MAVLink sequence number
every sender increments per frame: a jump from 17 to 20 means two frames never arrived. The
meter reads only the raw header bytes (seq, system, component) of frames it is handed, so it
costs a few byte lookups per datagram and no decoding. The figure shown is over the last few
seconds, because an operator wants to know whether a link is bad now, not on average.
"""
from __future__ import annotations

import collections
import time
from typing import Any

from dgf_mav.link.codec import split_frames

__all__ = ["LinkMeter", "flight_extras"]

V2, V1 = 0xFD, 0xFE


def frame_source(frame: bytes) -> tuple[int, int, int] | None:
    """(seq, sysid, compid) from a MAVLink 1 or 2 frame header."""
    if len(frame) >= 8 and frame[0] == V2:
        return frame[4], frame[5], frame[6]
    if len(frame) >= 6 and frame[0] == V1:
        return frame[2], frame[3], frame[4]
    return None


class LinkMeter:
    """Per-vehicle received/lost frame counts from sequence gaps; ``loss(i)`` over ``window_s``."""

    def __init__(self, n: int, *, window_s: float = 5.0) -> None:
        self.n = n
        self.received = [0] * n
        self.lost = [0] * n
        self._last: list[dict[tuple[int, int], int]] = [{} for _ in range(n)]
        self._window = window_s
        self._history: collections.deque[tuple[float, list[int], list[int]]] = collections.deque()

    def tap(self, i: int) -> Any:
        """A callable for vehicle ``i``'s received datagrams."""
        def on_datagram(data: bytes) -> None:
            self.feed(i, data)
        return on_datagram

    def feed(self, i: int, data: bytes) -> None:
        last = self._last[i]
        for _msgid, frame in split_frames(data):
            src = frame_source(frame)
            if src is None:
                continue
            seq, key = src[0], (src[1], src[2])
            prev = last.get(key)
            last[key] = seq
            self.received[i] += 1
            if prev is not None:
                gap = (seq - prev - 1) % 256
                if gap < 128:  # a larger jump is a duplicate or a reordered frame, not loss
                    self.lost[i] += gap

    def loss(self) -> list[float | None]:
        """Fraction of frames lost per vehicle over the recent window (None: nothing heard)."""
        now = time.monotonic()
        hist = self._history
        hist.append((now, list(self.received), list(self.lost)))
        while len(hist) > 2 and now - hist[1][0] >= self._window:
            hist.popleft()
        _, r0, l0 = hist[0]
        out: list[float | None] = []
        for i in range(self.n):
            r, lo = self.received[i] - r0[i], self.lost[i] - l0[i]
            if len(hist) == 1:
                r, lo = self.received[i], self.lost[i]
            out.append(round(lo / (r + lo), 4) if r + lo > 0 else None)
        return out


def flight_extras(flight: Any, meter: LinkMeter | None) -> dict[str, Any]:
    """What the page adds to a snapshot: per-vehicle loss and the loop's figures."""
    extra: dict[str, Any] = {}
    if meter is not None:
        extra["per_vehicle"] = [{"loss": x} for x in meter.loss()]
    stats = getattr(flight, "stats", None)
    if stats is not None and getattr(stats, "cycles", 0):
        recent = stats.recent()
        extra["loop"] = {"rate_hz": round(1.0 / flight.mission.control.dt, 3), "overruns": stats.overruns,
                         "p99_ms": recent.get("p99_ms"), "age_ms": recent.get("age_ms"), "cycles": stats.cycles}
    return extra
