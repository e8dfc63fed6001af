"""The view server over real sockets: access rules, commands, refusals counted, frames pushed.

Each test starts a :class:`ViewServer` on a free loopback port in the test's own event loop
and talks to it with aiohttp's client, the way a browser would.
"""
from __future__ import annotations

import asyncio
import json
from pathlib import Path
from typing import Any

import aiohttp
import pytest

from dgf_mav.errors import InputError
from dgf_mav.mission import load_mission
from dgf_mav.view import Access, Bind, LiveHub, ReplaySource, ViewServer, parse_bind
from tests.view.conftest import MISSIONS

MISSION = load_mission(MISSIONS / "two_holes.yaml")
pytestmark = pytest.mark.timeout(60)


def snapshot(t: float, n: int = 3, *, state: int = 1) -> dict[str, Any]:
    return {"t": t, "phase": "dgf", "paused": False, "n": n, "holes": ["A", "B"],
            "vehicles": [{"id": i, "q": [t + i, 2.0 * i], "alt": 10.0, "p": [1.0, 0.0], "state": state,
                          "hole": "A" if i % 2 else "B", "passed": False, "active": True} for i in range(n)]}


async def live(access: Access, **hub_kw: Any) -> tuple[LiveHub, ViewServer]:
    hub = LiveHub(MISSION, **hub_kw)
    await hub.__aenter__()
    server = ViewServer(access, hub=hub)
    await server.start()
    return hub, server


async def stop(hub: LiveHub, server: ViewServer) -> None:
    await hub.close()
    await server.close()


def base(server: ViewServer) -> str:
    return f"http://127.0.0.1:{server.port}"


def test_bind_parsing_and_the_remote_rule() -> None:
    assert parse_bind(None) == Bind("127.0.0.1", 8765)
    assert parse_bind("0") == Bind("127.0.0.1", 0)
    assert parse_bind(":9000") == Bind("127.0.0.1", 9000)
    assert parse_bind("[::1]:9000") == Bind("::1", 9000)
    assert parse_bind("localhost:80").loopback
    for bad in ("host:99999", "a:b:c", "[::1", "host:x", "ho/st:80"):
        with pytest.raises(InputError):
            parse_bind(bad)
    with pytest.raises(InputError, match="--view-remote"):
        Access.make(Bind("0.0.0.0", 8765))
    remote = Access.make(Bind("0.0.0.0", 8765), allow_remote=True)
    assert remote.token and len(remote.token) >= 16  # generated: the page must present it
    assert Access.make(Bind("127.0.0.1", 0)).token is None
    with pytest.raises(InputError, match="--view-token"):
        Access.make(Bind("127.0.0.1", 0), token="short")


async def test_token_is_required_on_every_api_and_socket_and_refusals_are_counted() -> None:
    hub, server = await live(Access.make(Bind("127.0.0.1", 0), token="s3cret-token"))
    try:
        async with aiohttp.ClientSession() as http:
            async with http.get(base(server) + "/") as r:  # the page itself holds no data
                assert r.status == 200 and "dgf-mav" in await r.text()
            for path in ("/api/info", "/api/scene", "/api/stats", "/api/info?token=wrong"):
                async with http.get(base(server) + path) as r:
                    assert r.status == 401, path
            with pytest.raises(aiohttp.WSServerHandshakeError):
                await http.ws_connect(base(server) + "/ws")
            async with http.get(base(server) + "/api/info", headers={"X-DGF-Token": "s3cret-token"}) as r:
                assert r.status == 200 and (await r.json())["mode"] == "live"
            ws = await http.ws_connect(base(server) + "/ws?token=s3cret-token")
            hello = json.loads((await ws.receive(timeout=10)).data)
            assert hello["type"] == "hello" and hello["scene"]["hole_names"] == ["A", "B"]
            await ws.close()
        assert server.stats.unauthorized == 5
    finally:
        await stop(hub, server)


async def test_dns_rebinding_host_and_cross_origin_requests_are_refused() -> None:
    hub, server = await live(Access.make(Bind("127.0.0.1", 0)))
    try:
        async with aiohttp.ClientSession() as http:
            async with http.get(base(server) + "/api/info", headers={"Host": "attacker.example:8765"}) as r:
                assert r.status == 403
            info = await (await http.get(base(server) + "/api/info")).json()
            key = info["command_key"]
            async with http.post(base(server) + "/api/command", data="pause",
                                 headers={"X-DGF-Key": key, "Origin": "http://attacker.example"}) as r:
                assert r.status == 403
            with pytest.raises(aiohttp.WSServerHandshakeError):
                await http.ws_connect(base(server) + "/ws", headers={"Origin": "http://attacker.example"})
        assert server.stats.bad_requests == 3 and server.stats.commands == 0
    finally:
        await stop(hub, server)


async def test_commands_need_the_key_are_parsed_strictly_and_reach_the_command_stream() -> None:
    hub, server = await live(Access.make(Bind("127.0.0.1", 0)))
    received: list[str] = []

    async def drain() -> None:
        async for name in hub.commands():
            received.append(name)

    pump = asyncio.create_task(drain())
    try:
        async with aiohttp.ClientSession() as http:
            key = (await (await http.get(base(server) + "/api/info")).json())["command_key"]
            url = base(server) + "/api/command"
            statuses = []
            for body, headers in ((b"pause", {}), (b"pause", {"X-DGF-Key": "nope"}),
                                  (b"fly-into-wall", {"X-DGF-Key": key}), (b"\xff\xfe", {"X-DGF-Key": key}),
                                  (b'{"cmd": 3}', {"X-DGF-Key": key}), (b"x" * 5000, {"X-DGF-Key": key}),
                                  (b"pause", {"X-DGF-Key": key}), (b'{"cmd": "Resume"}', {"X-DGF-Key": key})):
                async with http.post(url, data=body, headers=headers) as r:
                    statuses.append(r.status)
            async with http.get(url) as r:  # wrong method
                statuses.append(r.status)
        for _ in range(50):
            if len(received) == 2:
                break
            await asyncio.sleep(0.05)
        assert statuses == [403, 403, 400, 400, 400, 413, 202, 202, 405]
        assert received == ["pause", "resume"]
        assert server.stats.commands == 2 and server.stats.commands_refused == 6
    finally:
        pump.cancel()
        await stop(hub, server)


async def test_readonly_view_has_no_key_and_refuses_commands() -> None:
    hub, server = await live(Access.make(Bind("127.0.0.1", 0), readonly=True))
    try:
        async with aiohttp.ClientSession() as http:
            info = await (await http.get(base(server) + "/api/info")).json()
            assert info["readonly"] is True and "command_key" not in info
            async with http.post(base(server) + "/api/command", data="abort", headers={"X-DGF-Key": ""}) as r:
                assert r.status == 403 and "read-only" in (await r.json())["error"]
        assert server.stats.commands_refused == 1 and server.stats.commands == 0
    finally:
        await stop(hub, server)


async def test_socket_gets_hello_then_frames_with_events_and_survives_junk() -> None:
    hub, server = await live(Access.make(Bind("127.0.0.1", 0)))
    try:
        hub.on_event({"t": 0.0, "kind": "start", "n": 3})
        async with aiohttp.ClientSession() as http:
            ws = await http.ws_connect(base(server) + "/ws")
            assert json.loads((await ws.receive(timeout=10)).data)["type"] == "hello"
            await ws.send_str("not a ping")
            await ws.send_bytes(b"\x00\x01")
            frames: list[dict] = []
            events: list[dict] = []
            for k in range(1, 40):
                hub.on_state(snapshot(k * 0.05, state=3 if k > 20 else 4))
                if k == 25:
                    hub.on_event({"t": 1.25, "kind": "grant", "uav": 1, "hole": "A"})
                await asyncio.sleep(0.03)
                while True:
                    try:
                        msg = await ws.receive(timeout=0.001)
                    except asyncio.TimeoutError:
                        break
                    data = json.loads(msg.data)
                    if data["frame"] is not None:  # events before the first snapshot come alone
                        frames.append(data["frame"])
                    events += data["events"]
            await ws.close()
        ts = [f["t"] for f in frames]
        assert ts == sorted(ts) and len(ts) >= 5
        assert [e["kind"] for e in events] == ["start", "grant"]  # each event exactly once
        last = frames[-1]
        assert last["passage"]["A"]["holder"] == [1] and last["passage"]["B"]["holder"] == [0, 2]
        assert server.stats.bad_requests == 2
    finally:
        await stop(hub, server)


class StuckSocket:
    """A browser that stopped reading: every send waits forever (until the hub gives up)."""

    async def send_str(self, text: str) -> None:
        await asyncio.Event().wait()

    async def close(self) -> None:
        pass


class FastSocket:
    def __init__(self) -> None:
        self.frames: list[dict] = []

    async def send_str(self, text: str) -> None:
        data = json.loads(text)
        if data["type"] == "frame" and data["frame"] is not None:
            self.frames.append(data["frame"])

    async def close(self) -> None:
        pass


async def test_a_stuck_browser_loses_frames_and_is_dropped_while_others_get_every_newest_frame() -> None:
    hub = LiveHub(MISSION, send_timeout_s=1.0)
    async with hub:
        fast = FastSocket()
        stuck = asyncio.create_task(hub.serve(StuckSocket()))
        good = asyncio.create_task(hub.serve(fast))
        for k in range(1, 31):
            hub.on_state(snapshot(k * 0.1))  # the flight's call: returns at once whatever the clients do
            await asyncio.sleep(0.1)
        await asyncio.wait_for(stuck, 10)  # the stuck one was closed by the send timeout
        good.cancel()
        await asyncio.gather(good, return_exceptions=True)
    assert hub.stats.send_failures == 1
    ts = [f["t"] for f in fast.frames]
    assert ts == sorted(ts) and len(ts) >= 10 and ts[-1] >= 2.5


def test_replay_frames_are_the_record_rows(sim_record: Path) -> None:
    import numpy as np

    from dgf_mav.record import read_record

    rec = read_record(sim_record)
    src = ReplaySource(sim_record)
    for t in (0.0, 12.34, 30.0, 1e9, -5.0):
        frame = src.frame(t)
        k = frame["row"]
        assert rec.t[k] <= max(t, rec.t[0]) and (k == len(rec.t) - 1 or rec.t[k + 1] > t)
        q = np.array([v["q"] for v in frame["vehicles"]])
        assert np.allclose(q, rec.q[k], atol=1e-3)
        assert [v["state"] for v in frame["vehicles"]] == rec.state[k].tolist()
        passed = {name: int(((rec.hole[k] == h) & rec.through[k]).sum()) for h, name in enumerate(rec.hole_names)}
        assert {name: p["passed"] for name, p in frame["passage"].items()} == passed
    assert src.frame(1e9)["phase"] == "ended"
    assert len(src.frame(30.0)["trail"][0]) == 17  # 8 s of trail, every 0.5 s, oldest first


def test_partial_record_replays_up_to_its_last_whole_row(partial_record: Path) -> None:
    src = ReplaySource(partial_record)
    info = src.info()
    assert info["partial"] is True and info["metrics"] is None and 0 < src.rows
    assert src.frame(1e9)["phase"] == "record ends"
