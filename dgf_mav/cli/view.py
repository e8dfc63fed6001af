"""``dgf-mav view RECORD_DIR``: replay a record in the browser; also the ``fly --view`` flags.

The replay server runs until Ctrl-C or SIGTERM and prints its URL first (one line on stdout,
flushed), so scripts can read it. ``--bind`` with port 0 picks a free port.
"""
from __future__ import annotations

import argparse
import asyncio
import contextlib
import os
import signal
from pathlib import Path
from collections.abc import AsyncIterator
from typing import Any

from dgf_mav.cli.args import add_common

__all__ = ["FanOut", "add_parser", "add_view_flags", "attach_view", "live_view", "run_view", "view_access"]

TOKEN_ENV = "DGF_MAV_VIEW_TOKEN"


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("view", help="replay a sim or fly record in the browser",
                       description="Serve the swarm view for a record directory (also a partial one): play, "
                       "pause, speed and a time slider. Bound to localhost unless --remote is given.")
    p.add_argument("record", metavar="RECORD_DIR", type=Path, help="record directory (has samples.json)")
    p.add_argument("--bind", metavar="HOST:PORT", default="127.0.0.1:8765",
                   help="where to listen (default 127.0.0.1:8765; port 0 = any free port)")
    p.add_argument("--remote", action="store_true",
                   help="allow a non-loopback --bind; the page then needs the token (printed in the URL)")
    p.add_argument("--token", metavar="TOKEN", default=os.environ.get(TOKEN_ENV),
                   help=f"access token the page must present (or set {TOKEN_ENV}); generated with --remote")
    add_common(p)
    p.set_defaults(func=run_view)


def add_view_flags(p: argparse.ArgumentParser) -> None:
    """The live view's flags on ``fly``."""
    g = p.add_argument_group("live view in the browser")
    g.add_argument("--view", nargs="?", const="127.0.0.1:8765", metavar="HOST:PORT",
                   help="serve the live page (default 127.0.0.1:8765; port 0 = any free port); prints its URL")
    g.add_argument("--view-readonly", action="store_true", help="no operator buttons; every command refused")
    g.add_argument("--view-remote", action="store_true",
                   help="allow a non-loopback --view address; the page then needs the token")
    g.add_argument("--view-token", metavar="TOKEN", default=os.environ.get(TOKEN_ENV),
                   help=f"access token the page must present (or set {TOKEN_ENV}); generated with --view-remote")


def view_access(args: argparse.Namespace) -> Any:
    """The live view's access rules from ``fly``'s flags, or None without ``--view``; checked
    before anything flies, so a bad flag is exit 2 with the vehicles still on the ground."""
    from dgf_mav.errors import InputError
    from dgf_mav.view import Access, parse_bind

    if args.view is None:
        stray = [flag for flag, on in (("--view-readonly", args.view_readonly), ("--view-remote", args.view_remote))
                 if on]
        if stray:
            raise InputError(f"{stray[0]} needs --view")
        return None
    return Access.make(parse_bind(args.view, what="--view"), token=args.view_token or None,
                       allow_remote=args.view_remote, readonly=args.view_readonly)


class FanOut:
    """Several observers of one flight (MQTT and the page): each gets every call, and the first
    error is raised after all were served, so the flight counts it and no observer misses out."""

    def __init__(self, *observers: Any) -> None:
        self.observers = [o for o in observers if o is not None]

    @classmethod
    def of(cls, *observers: Any) -> Any:
        """The observer to hand a flight: None for none (the flight then builds no snapshots)."""
        present = [o for o in observers if o is not None]
        return None if not present else present[0] if len(present) == 1 else cls(*present)

    def _each(self, name: str, data: dict[str, Any]) -> None:
        error: Exception | None = None
        for o in self.observers:
            try:
                getattr(o, name)(data)
            except Exception as err:  # noqa: BLE001 - re-raised below, after the others
                error = error or err
        if error is not None:
            raise error

    def on_state(self, snapshot: dict[str, Any]) -> None:
        self._each("on_state", snapshot)

    def on_event(self, event: dict[str, Any]) -> None:
        self._each("on_event", event)


@contextlib.asynccontextmanager
async def live_view(access: Any, mission: Any) -> AsyncIterator[Any]:
    """Serve the live page for one flight; yields the hub (None when ``access`` is None).

    Entered before the flight starts and left after it ended, so the page shows the final
    ``end`` event before the server goes away.
    """
    if access is None:
        yield None
        return
    from dgf_mav.view import LiveHub, ViewServer

    hub = LiveHub(mission)
    async with hub, ViewServer(access, hub=hub) as server:
        print(f"view: {server.url}" + (" (read-only)" if access.readonly else ""), flush=True)
        yield hub


def attach_view(hub: Any, flight: Any, meter: Any = None) -> asyncio.Task[None]:
    """Link health and loop figures into the frames; page commands into ``flight.command``
    (the MQTT bridge's path). Returns the command pump task, to cancel after the flight."""
    from dgf_mav.view.health import flight_extras

    hub.extras = lambda: flight_extras(flight, meter)

    async def pump() -> None:
        async for name in hub.commands():
            flight.command(name)

    return asyncio.create_task(pump(), name="view-commands")


def run_view(args: argparse.Namespace) -> int:
    from dgf_mav.view import Access, ReplaySource, parse_bind

    access = Access.make(parse_bind(args.bind, what="--bind"), token=args.token or None, allow_remote=args.remote,
                         readonly=True, flags=("--bind", "--remote", "--token"))
    source = ReplaySource(args.record)
    if not source.rows:
        from dgf_mav.errors import InputError

        raise InputError(f"{args.record}: the record has no samples yet; nothing to replay")
    return asyncio.run(_serve(access, source, quiet=args.quiet))


async def _serve(access: Any, source: Any, *, quiet: bool) -> int:
    from dgf_mav.view import ViewServer

    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError, RuntimeError):
            loop.add_signal_handler(sig, stop.set)
    async with ViewServer(access, replay=source) as server:
        print(server.url, flush=True)
        if not quiet:
            info = source.info()
            print(f"replaying {info['mission']}: {info['n']} vehicles, {info['t1'] - info['t0']:.1f} s"
                  f"{' (partial record)' if info['partial'] else ''}; Ctrl-C to stop", flush=True)
        await stop.wait()
    return 0
