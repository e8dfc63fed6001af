"""``dgf-mav fly MISSION --px4 DIR / --ardupilot DIR``: a SITL swarm for the length of one flight.

The same launcher as ``dgf-mav sitl``, started before the flight and stopped after it, so
one command flies a mission on real autopilots. The instances' folders and logs go into the
flight's record (``<record>/sitl/``), beside the tlog they explain. ArduCopter runs at the
flight's ``--time-scale`` (its ``--speedup``), so mission time is the same on both sides.
A watcher reports the first instance that dies; ``fly`` then makes the safe stop of the
others and exits 3 naming it.
"""
from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable
from pathlib import Path

from dgf_mav.link.urls import Endpoint
from dgf_mav.sitl.plan import SwarmPlan
from dgf_mav.sitl.swarm import SitlError, SitlSwarm

__all__ = ["EmbeddedSitl"]


class EmbeddedSitl:
    """Async context manager: start, wait for every heartbeat, yield the endpoints, stop."""

    def __init__(self, plan: SwarmPlan, out_dir: Path, *, log: Callable[[str], None] = lambda text: None) -> None:
        self.plan = plan
        self.swarm = SitlSwarm(plan.autopilots, plan.builds, plan.homes, Path(out_dir), speedup=plan.speedup)
        self.log = log
        self.error: str | None = None

    @property
    def endpoints(self) -> list[Endpoint]:
        return [Endpoint("udpin", "127.0.0.1", port) for port in self.swarm.ports]

    async def __aenter__(self) -> "EmbeddedSitl":
        swarm = self.swarm
        kinds = ", ".join(f"{self.plan.autopilots.count(ap)} {ap}" for ap in sorted(set(self.plan.autopilots)))
        self.log(f"starting {swarm.count} SITL instances ({kinds}) in {swarm.out_dir}/")
        try:
            swarm.start()  # here, in the loop's (main) thread: see dgf_mav.sitl.swarm
            await asyncio.to_thread(swarm.wait_heartbeats)
        except BaseException:
            await asyncio.shield(asyncio.to_thread(swarm.stop))
            raise
        self.log(f"SITL swarm up: {swarm.count} vehicles on {swarm.url}")
        return self

    async def __aexit__(self, *exc: object) -> None:
        await asyncio.shield(asyncio.to_thread(self.swarm.stop))

    def failed(self) -> str | None:
        """The first dead instance, named with its log's last line; ``None`` while all run."""
        if self.error is None:
            try:
                self.swarm.check()
            except SitlError as err:
                self.error = str(err)
        return self.error

    async def watch(self, on_failure: Callable[[str], None], period: float = 0.5) -> None:
        """Call ``on_failure`` once, with the message, when an instance dies; runs until cancelled."""
        while True:
            message = self.failed()
            if message is not None:
                with contextlib.suppress(Exception):
                    on_failure(message)
                return
            await asyncio.sleep(period)
