"""MAVLink telemetry log (``.tlog``): every frame sent and received, as QGroundControl writes it.

Format (what pymavlink's ``mavlogdump.py`` and QGC read): for each frame an 8-byte big-endian
timestamp in microseconds since the Unix epoch, then the raw frame. One datagram may carry
several frames; each gets its own timestamp, because readers parse exactly one frame after a
timestamp. Buffered and flushed on a schedule, so a ``kill -9`` loses at most that window.
"""
from __future__ import annotations

import struct
import time
from pathlib import Path

from dgf_mav.link.codec import split_frames

_STAMP = struct.Struct(">Q")


class TlogWriter:
    def __init__(self, path: str | Path, *, flush_every_s: float = 1.0) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "ab", buffering=1 << 16)
        self._flush_every = flush_every_s
        self._next_flush = time.monotonic() + flush_every_s
        self.frames = 0
        self.closed = False

    def write(self, raw: bytes, t_unix: float | None = None) -> None:
        """Log one datagram (split into its frames); junk bytes between frames are not kept."""
        if self.closed:
            return
        stamp = _STAMP.pack(int((time.time() if t_unix is None else t_unix) * 1e6))
        f = self._file
        for _msgid, frame in split_frames(raw):
            f.write(stamp)
            f.write(frame)
            self.frames += 1
        if time.monotonic() >= self._next_flush:
            self.flush()

    def flush(self) -> None:
        if not self.closed:
            self._file.flush()
            self._next_flush = time.monotonic() + self._flush_every

    def close(self) -> None:
        if not self.closed:
            self._file.flush()
            self._file.close()
            self.closed = True
