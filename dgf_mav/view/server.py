"""The web server behind the page: aiohttp, in the flight's own event loop.

Why aiohttp: one well-kept package serves HTTP and WebSockets and embeds in a running loop
(``AppRunner``) without taking over signals, which ``fly`` needs for its safe stop. The
server only reads from the hub or the replay source; the one way into a flight is
:meth:`LiveHub.submit`, drained by the CLI into ``Flight.command`` (the MQTT bridge's path).
Every refusal is counted in :class:`ViewStats`; no request can raise into the flight.

Routes: ``/`` and ``/static/*`` (the page, bundled: no CDN), ``/api/info``, ``/api/scene``,
``/api/stats``; live: ``/ws`` (frames, at most 10 Hz) and ``POST /api/command``; replay:
``/api/frame?t=S`` and ``/api/events?until=S``.
"""
from __future__ import annotations

import asyncio
import contextlib
import importlib.resources
import logging
import math
from typing import Any

from aiohttp import WSMsgType, web

from dgf_mav.errors import InputError
from dgf_mav.jsonsafe import dumps
from dgf_mav.mqtt import BadCommand, parse_command
from dgf_mav.view.access import Access
from dgf_mav.view.hub import LiveHub, ViewStats
from dgf_mav.view.replay import ReplaySource

__all__ = ["ViewServer"]

log = logging.getLogger("dgf_mav.view")
STATIC = {"index.html": "text/html", "app.js": "text/javascript", "style.css": "text/css"}
MAX_BODY = 1024
# Scripts only from us; inline style attributes for the colour dots; sockets back to us only.
CSP = "default-src 'self'; style-src 'self' 'unsafe-inline'; connect-src 'self' ws: wss:"


def _json(data: Any, status: int = 200) -> web.Response:
    return web.Response(text=dumps(data, compact=True), status=status, content_type="application/json",
                        headers={"Cache-Control": "no-store"})


def _asset(name: str) -> bytes:
    return (importlib.resources.files("dgf_mav.view") / "static" / name).read_bytes()


class ViewServer:
    """``async with ViewServer(access, hub=...)`` (live) or ``replay=...``; ``url`` once started."""

    def __init__(self, access: Access, *, hub: LiveHub | None = None, replay: ReplaySource | None = None) -> None:
        if (hub is None) == (replay is None):
            raise ValueError("a view serves either a live hub or a replay")
        self.access, self.hub, self.replay = access, hub, replay
        self.stats: ViewStats = hub.stats if hub is not None else ViewStats()
        self.port: int | None = None
        self._runner: web.AppRunner | None = None
        self._assets = {name: _asset(name) for name in STATIC}

    # -- lifecycle -------------------------------------------------------------------------

    async def __aenter__(self) -> "ViewServer":
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    async def start(self) -> str:
        app = web.Application(middlewares=[self._guard], client_max_size=MAX_BODY)
        app.router.add_get("/", self._index)
        app.router.add_get("/static/{name}", self._static)
        app.router.add_get("/api/info", self._info)
        app.router.add_get("/api/scene", self._scene)
        app.router.add_get("/api/stats", self._stats)
        if self.hub is not None:
            app.router.add_get("/ws", self._ws)
            app.router.add_post("/api/command", self._command)
        else:
            app.router.add_get("/api/frame", self._frame)
            app.router.add_get("/api/events", self._events)
        self._runner = web.AppRunner(app, access_log=None, handle_signals=False, shutdown_timeout=1.0)
        await self._runner.setup()
        site = web.TCPSite(self._runner, self.access.bind.host, self.access.bind.port)
        try:
            await site.start()
        except OSError as err:
            await self._runner.cleanup()
            self._runner = None
            raise InputError(f"--view {self.access.bind.url_host()}:{self.access.bind.port}: cannot listen: "
                             f"{err.strerror or err}") from None
        self.port = int(self._runner.addresses[0][1])
        return self.url

    async def close(self) -> None:
        runner, self._runner = self._runner, None
        if runner is not None:
            with contextlib.suppress(Exception):
                await runner.cleanup()

    @property
    def url(self) -> str:
        host = self.access.bind.url_host()
        if host in ("0.0.0.0", "[::]"):
            host = "127.0.0.1" if host == "0.0.0.0" else "[::1]"
        query = f"?token={self.access.token}" if self.access.token else ""
        return f"http://{host}:{self.port}/{query}"

    # -- guard: every refusal counted, nothing escapes ---------------------------------------

    @web.middleware
    async def _guard(self, request: web.Request, handler: Any) -> web.StreamResponse:
        try:
            refused = self.access.check_host(request.host)
            if refused is None and request.path.startswith(("/api/", "/ws")):
                token = request.headers.get("X-DGF-Token") or request.query.get("token")
                if not self.access.token_ok(token):
                    self.stats.unauthorized += 1
                    return _json({"error": "token required"}, 401)
            if refused is not None:
                self.stats.bad_requests += 1
                return _json({"error": refused[1]}, refused[0])
            return await handler(request)
        except web.HTTPException as err:
            if err.status >= 400:
                self.stats.bad_requests += 1
            raise
        except (asyncio.CancelledError, ConnectionError):
            raise
        except Exception as err:  # a bug in a handler answers 500; the flight goes on
            self.stats.bad_requests += 1
            log.warning("view: %s %s failed: %r", request.method, request.path, err)
            return _json({"error": "internal error"}, 500)

    def _refuse(self, status: int, reason: str) -> web.Response:
        self.stats.bad_requests += 1
        return _json({"error": reason}, status)

    # -- pages and metadata ----------------------------------------------------------------

    async def _index(self, request: web.Request) -> web.Response:
        return web.Response(body=self._assets["index.html"], content_type="text/html",
                            headers={"Cache-Control": "no-store", "X-Frame-Options": "DENY",
                                     "Content-Security-Policy": CSP})

    async def _static(self, request: web.Request) -> web.Response:
        name = request.match_info["name"]
        if name not in STATIC:
            return self._refuse(404, "no such asset")
        return web.Response(body=self._assets[name], content_type=STATIC[name],
                            headers={"Cache-Control": "no-store"})

    async def _info(self, request: web.Request) -> web.Response:
        live = self.hub is not None
        info: dict[str, Any] = (
            {"mode": "live", "mission": self.hub.mission_name, "ended": self.hub.ended} if live
            else self.replay.info())  # type: ignore[union-attr]
        info["readonly"] = self.access.readonly or not live
        if live and not self.access.readonly:
            info["command_key"] = self.access.command_key
        return _json(info)

    async def _scene(self, request: web.Request) -> web.Response:
        return _json(self.hub.scene if self.hub is not None else self.replay.scene)  # type: ignore[union-attr]

    async def _stats(self, request: web.Request) -> web.Response:
        return _json({**self.stats.as_dict(), "clients": self.hub.clients if self.hub is not None else 0})

    # -- live ------------------------------------------------------------------------------

    async def _ws(self, request: web.Request) -> web.StreamResponse:
        hub = self.hub
        assert hub is not None
        refused = self.access.check_origin(request.headers.get("Origin"), request.host)
        if refused is not None:
            return self._refuse(*refused)
        if hub.full():
            return self._refuse(503, "too many pages open")
        ws = web.WebSocketResponse(heartbeat=10.0, max_msg_size=MAX_BODY)
        await ws.prepare(request)
        sender = asyncio.create_task(hub.serve(ws), name="view-client")
        try:
            async for msg in ws:  # pages only say "ping"; anything else is counted and ignored
                if msg.type == WSMsgType.TEXT and msg.data == "ping":
                    continue
                if msg.type in (WSMsgType.TEXT, WSMsgType.BINARY):
                    self.stats.bad_requests += 1
                elif msg.type == WSMsgType.ERROR:
                    break
        finally:
            sender.cancel()
            await asyncio.gather(sender, return_exceptions=True)
            with contextlib.suppress(Exception):
                await ws.close()
        return ws

    async def _command(self, request: web.Request) -> web.Response:
        refused = (self.access.check_origin(request.headers.get("Origin"), request.host)
                   or self.access.check_command(request.headers.get("X-DGF-Key")))
        if refused is not None:
            self.stats.commands_refused += 1
            return self._refuse(*refused)
        if request.content_length is not None and request.content_length > MAX_BODY:
            self.stats.commands_refused += 1
            return self._refuse(413, f"body over {MAX_BODY} bytes")
        try:
            name = parse_command(await request.read())
        except BadCommand as err:
            self.stats.commands_refused += 1
            return self._refuse(400, str(err))
        except web.HTTPRequestEntityTooLarge:
            self.stats.commands_refused += 1
            return self._refuse(413, f"body over {MAX_BODY} bytes")
        assert self.hub is not None
        if not self.hub.submit(name):
            return self._refuse(503, "commands are not being taken; try again")
        return _json({"accepted": name}, 202)

    # -- replay ----------------------------------------------------------------------------

    def _time(self, request: web.Request, key: str) -> float | None:
        text = request.query.get(key, "0")
        try:
            value = float(text)
        except ValueError:
            return None
        return value if math.isfinite(value) else None

    async def _frame(self, request: web.Request) -> web.Response:
        t = self._time(request, "t")
        trail = self._time(request, "trail") if "trail" in request.query else 8.0
        if t is None or trail is None:
            return self._refuse(400, "t and trail must be finite numbers of seconds")
        assert self.replay is not None
        return _json(self.replay.frame(t, trail_s=min(max(trail, 0.0), 60.0)))

    async def _events(self, request: web.Request) -> web.Response:
        until = self._time(request, "until") if "until" in request.query else math.inf
        if until is None:
            return self._refuse(400, "until must be a finite number of seconds")
        assert self.replay is not None
        return _json(self.replay.events_until(until, limit=2000))
