"""Supervision of a flight's tasks: the first one that fails — raises, returns when it must run
for the whole flight, or stops beating — is reported once, so the flight can make its safe stop.

Why this exists: an asyncio task that raises dies silently until someone awaits it, and a
flight awaits its control loop only at the very end. A DGF step that raised three seconds in
used to leave ``Flight.run()`` waiting for a DGF phase that could never end, with the vehicles
falling back on their own failsafe. Here every task gets a done-callback, and periodic tasks
(control loop, GCS heartbeat, TIMESYNC) declare how long they may go without a beat; a
watchdog turns silence into a failure of its own (:class:`TaskHung`).

The supervisor only reports; what a failure means (safe stop, ``internal_error`` event,
exit code 4) is the flight's business.
"""
from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from typing import Any

__all__ = ["GuardedTlog", "Supervisor", "TaskFailure", "TaskHung", "TaskReturned"]


class TaskHung(Exception):
    """A periodic task has not beaten within its limit (awaiting something that never comes)."""


class TaskReturned(Exception):
    """A task that must run for the whole flight returned early."""


@dataclass(frozen=True)
class TaskFailure:
    task: str
    error: BaseException

    @property
    def message(self) -> str:
        return f"task {self.task!r} failed: {type(self.error).__name__}: {self.error}"


@dataclass
class _Beat:
    limit_s: float
    last: float


class Supervisor:
    """Spawns and watches tasks; ``on_failure`` is called once, for the first failure only."""

    def __init__(self, on_failure: Callable[[TaskFailure], None]) -> None:
        self._on_failure = on_failure
        self._tasks: set[asyncio.Task] = set()
        self._forever: set[str] = set()
        self._beats: dict[str, _Beat] = {}
        self.failure: TaskFailure | None = None
        self.later_failures = 0  # failures after the first (often consequences of it)
        self.stopping = False

    def spawn(self, coro: Awaitable[Any], name: str, *, forever: bool = False,
              beat_limit_s: float | None = None) -> asyncio.Task:
        """Run ``coro`` as a supervised task. ``forever``: returning early is a failure;
        ``beat_limit_s``: the task calls :meth:`beat` at least this often (wall seconds)."""
        task = asyncio.ensure_future(coro)
        task.set_name(name)
        self._tasks.add(task)
        if forever:
            self._forever.add(name)
        if beat_limit_s is not None:
            self._beats[name] = _Beat(beat_limit_s, time.monotonic())
        task.add_done_callback(self._done)
        return task

    def beat(self, name: str) -> None:
        b = self._beats.get(name)
        if b is not None:
            b.last = time.monotonic()

    def fail(self, task: str, error: BaseException) -> None:
        """Report a failure found outside a task (a callback, a write at the end)."""
        if self.failure is not None:
            self.later_failures += 1
            return
        self.failure = TaskFailure(task, error)
        self._on_failure(self.failure)

    def loop_exception(self, loop: asyncio.AbstractEventLoop, context: dict[str, Any]) -> None:
        """Event-loop exception handler: an exception in a callback (a socket's
        ``datagram_received``) would otherwise only be logged while the flight flew on."""
        error = context.get("exception")
        if isinstance(error, Exception):
            self.fail(f"callback ({context.get('message', 'event loop')})", error)
        else:
            loop.default_exception_handler(context)

    def _done(self, task: asyncio.Task) -> None:
        self._tasks.discard(task)
        name = task.get_name()
        self._beats.pop(name, None)
        if task.cancelled() or self.stopping:
            return
        error = task.exception()
        if error is None and name in self._forever:
            error = TaskReturned(f"{name} returned while the flight was running")
        if error is not None:
            self.fail(name, error)

    async def watch(self, period_s: float = 0.05, on_late: Callable[[float], None] | None = None) -> None:
        """Watchdog over the beats; runs until cancelled. ``on_late(gap)`` hears how long the
        watchdog itself went without running: a gap much longer than its period means the whole
        event loop was held (a blocking call, a suspended process), which is a stall, not a hang
        of the tasks that missed their beats meanwhile."""
        last = time.monotonic()
        while True:
            await asyncio.sleep(period_s)
            now = time.monotonic()
            gap, last = now - last, now
            if on_late is not None:
                on_late(gap)
            if self._beats and gap > 0.5 * min(b.limit_s for b in self._beats.values()):
                self.pause_beats()
            for name, b in list(self._beats.items()):
                if now - b.last > b.limit_s and not self.stopping:
                    self._beats.pop(name, None)
                    self.fail(name, TaskHung(f"{name} has not run for {now - b.last:.1f} s "
                                             f"(limit {b.limit_s:g} s)"))

    def pause_beats(self) -> None:
        """Forget every beat's past (after a stall the loop was not at fault)."""
        now = time.monotonic()
        for b in self._beats.values():
            b.last = now

    async def stop(self, timeout_s: float = 5.0) -> None:
        """Cancel every task and wait for them (bounded: a task that ignores cancellation is left)."""
        self.stopping = True
        tasks = [t for t in self._tasks if t is not asyncio.current_task()]
        for t in tasks:
            t.cancel()
        if tasks:
            with contextlib.suppress(Exception):
                await asyncio.wait(tasks, timeout=timeout_s)


class GuardedTlog:
    """The tlog as the sessions see it: a failed write (disk full, file gone) is reported once
    to the supervisor, and then no more is written, instead of an exception inside a socket
    callback that the event loop would only log."""

    def __init__(self, tlog: Any, on_error: Callable[[str, BaseException], None]) -> None:
        self._tlog = tlog
        self._on_error = on_error
        self.failed = False

    @property
    def frames(self) -> int:
        return self._tlog.frames

    def write(self, raw: bytes, t_unix: float | None = None) -> None:
        if self.failed:
            return
        try:
            self._tlog.write(raw, t_unix)
        except Exception as err:  # noqa: BLE001 - reported to the supervisor, which stops the flight
            self.failed = True
            self._on_error("tlog", err)

    def flush(self) -> None:
        if not self.failed:
            self._tlog.flush()
