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
from typing import Any

from dgf_mav.cli.args import add_common

__all__ = ["access_from_args", "add_parser", "add_view_flags", "run_view"]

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


def access_from_args(bind: str, *, remote: bool, token: str | None, readonly: bool) -> Any:
    from dgf_mav.view import Access, parse_bind

    return Access.make(parse_bind(bind, what="--view"), token=token or None, allow_remote=remote, readonly=readonly)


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
