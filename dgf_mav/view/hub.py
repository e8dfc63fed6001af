"""The live side of the page: a flight observer that fans frames out to browsers.

The flight calls :meth:`LiveHub.on_state` and :meth:`LiveHub.on_event` from its control loop;
both only store a reference or append to a bounded deque and return, so no browser can cost
the loop a cycle. One broadcaster task, at most ``rate_hz`` (10) per second, turns the newest
snapshot into one JSON text shared by every client and wakes each client's sender. A sender
still busy with the previous frame (a slow or dead browser) is not queued behind: the frame
is counted as dropped and the client simply gets the newest one when it is free again.
Events are kept in a bounded ring with sequence numbers, so each client receives every event
it has not seen yet, or a count of those that were too old to keep.
"""
from __future__ import annotations

import asyncio
import collections
import contextlib
import logging
import time
from collections.abc import AsyncIterator, Callable
from dataclasses import asdict, dataclass
from typing import Any

from dgf_mav.jsonsafe import dumps
from dgf_mav.view.scene import passage, scene

__all__ = ["LiveHub", "ViewStats"]

log = logging.getLogger("dgf_mav.view")


@dataclass
class ViewStats:
    """What the view did and refused; shown on the page and readable by tests."""

    connects: int = 0
    disconnects: int = 0
    frames_built: int = 0
    frames_sent: int = 0
    frames_dropped: int = 0  # a client was still sending the previous frame (newest wins)
    events_skipped: int = 0  # a client fell behind the event ring
    send_failures: int = 0  # a client timed out or vanished mid-send and was closed
    bad_requests: int = 0
    unauthorized: int = 0
    commands: int = 0
    commands_refused: int = 0
    commands_dropped: int = 0

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


class _Client:
    def __init__(self, ws: Any, cursor: int) -> None:
        self.ws = ws
        self.cursor = cursor  # seq of the last event this client has
        self.wake = asyncio.Event()
        self.busy = False


class LiveHub:
    """Observer of one flight (``on_state``/``on_event``) and the source of operator commands."""

    def __init__(self, mission: Any, hole_names: list[str] | None = None, *, rate_hz: float = 10.0,
                 trail_s: float = 8.0, trail_step_s: float = 0.5, keep_events: int = 500,
                 send_timeout_s: float = 5.0, max_clients: int = 16,
                 extras: Callable[[], dict[str, Any]] | None = None) -> None:
        if rate_hz <= 0:
            raise ValueError("rate_hz must be positive")
        self.scene = scene(mission, hole_names)
        self.mission_name = mission.name
        self.period = 1.0 / min(rate_hz, 10.0)
        self.stats = ViewStats()
        self.extras = extras
        self.max_clients = max_clients
        self.send_timeout_s = send_timeout_s
        self._trail_s, self._trail_step = trail_s, trail_step_s
        keep = max(1, int(trail_s / trail_step_s))
        self._trail: collections.deque[list[list[float]]] = collections.deque(maxlen=keep)
        self._next_trail = 0.0
        self._snapshot: dict[str, Any] | None = None
        self._snap_seq = 0
        self._built_seq = -1
        self._frame_text = "null"
        self._frame: dict[str, Any] | None = None
        self._events: collections.deque[tuple[int, str]] = collections.deque(maxlen=keep_events)
        self._event_seq = 0
        self.ended = False
        self._clients: set[_Client] = set()
        self._commands: asyncio.Queue[str] = asyncio.Queue(maxsize=64)
        self._task: asyncio.Task[None] | None = None

    # -- the flight's side: O(1), never raises ----------------------------------------------

    def on_state(self, snapshot: dict[str, Any]) -> None:
        self._snapshot = snapshot
        self._snap_seq += 1

    def on_event(self, event: dict[str, Any]) -> None:
        self._event_seq += 1
        self._events.append((self._event_seq, event))  # type: ignore[arg-type]  # encoded by the broadcaster
        if event.get("kind") == "envelope" and event.get("fence"):
            self.scene = {**self.scene, "fence": event["fence"]}
        if event.get("kind") == "end":
            self.ended = True

    # -- commands --------------------------------------------------------------------------

    def submit(self, name: str) -> bool:
        """A validated command from a page; False when nobody drains commands fast enough."""
        try:
            self._commands.put_nowait(name)
        except asyncio.QueueFull:
            self.stats.commands_dropped += 1
            return False
        self.stats.commands += 1
        return True

    async def commands(self) -> AsyncIterator[str]:
        while True:
            yield await self._commands.get()

    # -- lifecycle -------------------------------------------------------------------------

    async def __aenter__(self) -> "LiveHub":
        self._task = asyncio.create_task(self._broadcast(), name="view-broadcast")
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    async def close(self, *, flush_timeout_s: float = 1.0) -> None:
        """Push the last frame and the final events (``end``) before the page loses us."""
        if self._task is None:
            return
        with contextlib.suppress(Exception):
            self._build()
            for client in list(self._clients):
                client.wake.set()
            deadline = time.monotonic() + flush_timeout_s
            while time.monotonic() < deadline and any(c.busy or c.wake.is_set() or c.cursor < self._event_seq
                                                      for c in self._clients):
                await asyncio.sleep(0.02)
        task, self._task = self._task, None
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)
        for client in list(self._clients):  # the server's handler then ends the client's sender
            with contextlib.suppress(Exception):
                await client.ws.close()

    @property
    def clients(self) -> int:
        return len(self._clients)

    # -- what a new client is told first ---------------------------------------------------

    def hello(self) -> dict[str, Any]:
        return {"type": "hello", "scene": self.scene, "trail": self._trail_per_vehicle(), "ended": self.ended}

    def _trail_per_vehicle(self) -> list[list[list[float]]]:
        if not self._trail:
            return []
        n = min(len(s) for s in self._trail)
        return [[s[i] for s in self._trail] for i in range(n)]

    # -- serving one WebSocket -------------------------------------------------------------

    def full(self) -> bool:
        return len(self._clients) >= self.max_clients

    async def serve(self, ws: Any) -> None:
        """Send this client everything until it goes away; returns when it has."""
        first = max(0, self._event_seq - 200)  # a new page gets the recent log, not all of it
        client = _Client(ws, first)
        self._clients.add(client)
        self.stats.connects += 1
        try:
            await asyncio.wait_for(ws.send_str(dumps(self.hello(), compact=True)), self.send_timeout_s)
            client.wake.set()
            while True:
                await client.wake.wait()
                client.wake.clear()
                client.busy = True
                try:
                    text = self._message(client)
                    await asyncio.wait_for(ws.send_str(text), self.send_timeout_s)
                    self.stats.frames_sent += 1
                finally:
                    client.busy = False
        except (asyncio.TimeoutError, ConnectionError, RuntimeError) as err:
            self.stats.send_failures += 1
            log.debug("view client dropped: %r", err)
        finally:
            self._clients.discard(client)
            self.stats.disconnects += 1

    def _message(self, client: _Client) -> str:
        oldest = self._events[0][0] if self._events else self._event_seq + 1
        skipped = max(0, oldest - 1 - client.cursor)
        if skipped:
            self.stats.events_skipped += skipped
        parts = []
        for seq, event in self._events:
            if seq > client.cursor:
                try:
                    parts.append(dumps({"seq": seq, **event}, compact=True))  # type: ignore[dict-item]
                except (TypeError, ValueError):
                    continue
        client.cursor = self._event_seq
        return (f'{{"type":"frame","frame":{self._frame_text},"events":[{",".join(parts)}],'
                f'"skipped":{skipped},"stats":{dumps(self.stats.as_dict(), compact=True)},'
                f'"clients":{len(self._clients)}}}')

    # -- the broadcaster -------------------------------------------------------------------

    def _sample_trail(self) -> None:
        now = time.monotonic()
        if self._snapshot is not None and now >= self._next_trail:
            self._next_trail = now + self._trail_step
            self._trail.append([list(v.get("q") or (None, None)) for v in self._snapshot.get("vehicles", ())])

    def _build(self) -> bool:
        """Encode the newest snapshot once for every client; False when there is nothing new."""
        if self._snap_seq == self._built_seq or self._snapshot is None:
            return False
        self._built_seq = self._snap_seq
        frame = dict(self._snapshot)
        if self.extras is not None:
            try:
                extra = dict(self.extras())
            except Exception:  # link health is a nicety; a bug there must not stop the frames
                log.debug("view extras failed", exc_info=True)
                extra = {}
            per_vehicle = extra.pop("per_vehicle", None)
            if per_vehicle:
                frame["vehicles"] = [{**v, **x} for v, x in zip(frame.get("vehicles", ()), per_vehicle)]
            for key, value in extra.items():
                frame.setdefault(key, value)  # what the flight says itself wins
        frame["passage"] = passage(frame, self.scene["holes"])
        frame["ended"] = self.ended
        try:
            self._frame_text = dumps(frame, compact=True)
        except (TypeError, ValueError):
            log.debug("view frame not encodable", exc_info=True)
            return False
        self._frame = frame
        self.stats.frames_built += 1
        return True

    async def _broadcast(self) -> None:
        while True:
            await asyncio.sleep(self.period)
            self._sample_trail()
            if not self._clients:
                continue
            try:
                new = self._build()
            except Exception:
                log.debug("view frame failed", exc_info=True)
                continue
            for client in self._clients:
                if not new and client.cursor >= self._event_seq:
                    continue
                if new and (client.busy or client.wake.is_set()):
                    self.stats.frames_dropped += 1
                client.wake.set()

    @property
    def frame(self) -> dict[str, Any] | None:
        """The last frame built (for tests and the benchmark)."""
        return self._frame
