"""The swarm as links: one :class:`~dgf_mav.link.session.VehicleSession` per vehicle, and what is
done to all of them at once (open, ask in parallel, GCS heartbeat, TIMESYNC, link figures).

Why gathered actions fail as one :class:`LinkError`: arming 27 of 28 vehicles is not a state a
swarm flight can continue from, and the first failure with a count says what to fix.
"""
from __future__ import annotations

import asyncio
import statistics
from collections.abc import Awaitable, Callable, Iterable
from typing import Any

from dgf_mav.errors import LinkError
from dgf_mav.link.clock import ScaledClock
from dgf_mav.link.session import VehicleSession

__all__ = ["Fleet", "short_list"]


def short_list(items: list[str], limit: int = 6) -> str:
    more = f" (+{len(items) - limit} more)" if len(items) > limit else ""
    return ", ".join(items[:limit]) + more


def _median_ms(values: list[float]) -> float | None:
    return round(statistics.median(values) * 1e3, 3) if values else None


class Fleet:
    def __init__(self, sessions: list[VehicleSession], clock: ScaledClock) -> None:
        self.sessions = sessions
        self.clock = clock
        self._uplink = 0.0
        self._next_uplink = 0.0

    def __iter__(self):
        return iter(self.sessions)

    def __len__(self) -> int:
        return len(self.sessions)

    def __getitem__(self, i: int) -> VehicleSession:
        return self.sessions[i]

    async def open(self) -> None:
        for s in self.sessions:
            await s.open()

    def close(self) -> None:
        for s in self.sessions:
            s.close()

    async def all(self, action: Callable[[VehicleSession], Awaitable[Any]], what: str,
                  sessions: Iterable[VehicleSession] | None = None) -> None:
        sessions = list(self.sessions if sessions is None else sessions)
        results = await asyncio.gather(*(action(s) for s in sessions), return_exceptions=True)
        failed = [(s, r) for s, r in zip(sessions, results) if isinstance(r, BaseException)]
        for _, r in failed:
            if not isinstance(r, Exception):
                raise r  # cancellation and the like go through untouched
        if failed:
            first = failed[0][1]
            if not isinstance(first, LinkError):
                raise first  # a bug, not a link problem: let supervision report it
            more = f" (and {len(failed) - 1} more)" if len(failed) > 1 else ""
            raise LinkError(f"{what} failed: {first}{more}")

    def check_sysids(self, emit: Callable[..., Any]) -> None:
        """Two links answering with one system id are refused: their commands and telemetry
        would be indistinguishable downstream (a router, a GCS, the tlog), and a copy-pasted
        SYSID parameter is the usual cause, so the operator must fix it before anything flies."""
        seen: dict[tuple[int, int], int] = {}
        for s in self.sessions:
            if s.target is None:
                continue
            other = seen.setdefault(s.target, s.index)
            if other != s.index:
                a, b = self.sessions[other], s
                emit("sysid_collision", sysid=s.target[0], compid=s.target[1], uavs=[a.index, b.index],
                     urls=[str(a.endpoint), str(b.endpoint)])
                raise LinkError(f"sysid collision: {a.endpoint} and {b.endpoint} both answer as MAVLink system "
                                f"{s.target[0]} (component {s.target[1]}); give every vehicle its own MAV_SYS_ID")

    def check_autopilots(self, emit: Callable[..., Any], after: int = 3) -> None:
        """A link where only an autopilot we cannot fly answers (``after`` heartbeats of it and
        none of PX4/ArduPilot) is refused at once, naming it, instead of a timeout."""
        for s in self.sessions:
            if s.target is None:
                for (sysid, _), (name, count) in s.unsupported.items():
                    if count >= after:
                        raise LinkError(f"{s.endpoint}: system {sysid} is {name}; dgf-mav flies PX4 and "
                                        f"ArduPilot only (their mode numbers mean something else elsewhere)")

    def uplink_estimate(self, now: float) -> float:
        """Median one-way delay over vehicles with a measured round trip; refreshed each second."""
        if now >= self._next_uplink:
            self._next_uplink = now + 1.0
            measured = [s.rtt.one_way for s in self.sessions if s.rtt.measured]
            self._uplink = statistics.median(measured) if measured else 0.0
        return self._uplink

    async def heartbeats(self, beat: Callable[[], None] = lambda: None) -> None:
        """GCS heartbeat at 1 Hz mission time on every link (PX4 counts a GCS as connected by it);
        ``beat`` tells the supervisor the task is alive."""
        while True:
            for s in self.sessions:
                s.send_gcs_heartbeat()
            beat()
            await self.clock.sleep(1.0)

    async def timesync(self, beat: Callable[[], None] = lambda: None) -> None:
        while True:
            for s in self.sessions:
                if s.target is not None:
                    s.send_timesync()
            beat()
            await self.clock.sleep(1.0)

    def link_summary(self, *, tlog_frames: int) -> dict[str, Any]:
        ss = self.sessions
        link: dict[str, Any] = {
            "sent_commands": sum(s.commands.sent for s in ss),
            "command_retries": sum(s.commands.retries for s in ss),
            "rtt_ms_median": _median_ms([s.rtt.one_way * 2 for s in ss if s.rtt.measured]),
            "origin_sources": sorted({s.origin_source for s in ss if s.origin_source}),
            "tlog_frames": tlog_frames,
            "stray_acks": sum(s.commands.stray_acks for s in ss),
            "foreign_frames": sum(s.foreign_frames for s in ss),
            "foreign_vehicles": sorted({f"{s.index}:{src[0]}/{src[1]}" for s in ss for src in s.foreign_autopilots}),
            "peer_moves": sum(getattr(s.channel, "peer_moves", 0) for s in ss)}
        rejected: dict[str, int] = {}
        decode: dict[str, int] = {}
        for s in ss:
            for k, v in s.rejected.items():
                rejected[k] = rejected.get(k, 0) + v
            for k, v in s.codec.stats.as_dict().items():
                decode[k] = decode.get(k, 0) + v
        link["rejected"] = dict(sorted(rejected.items()))
        link.update({f"rx_{k}": v for k, v in decode.items()})
        return link
