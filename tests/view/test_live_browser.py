"""``dgf-mav fly --view`` against the embedded mock swarm, watched by a real headless Chromium.

One flight serves every check, in the order an operator would meet them: the vehicles appear
and move, their colours follow their motion states, pause holds the swarm at rest and resume
flies on, a reload gets the live state back, what the page showed matches the record, and
abort from the page ends the flight with the safe stop.
"""
from __future__ import annotations

import json
import math
import os
import queue
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dgf_mav.record import read_record
from tests.view.browser import js, wait_for
from tests.view.conftest import MISSIONS, ROOT

pytestmark = [pytest.mark.slow, pytest.mark.timeout(240)]
N = 4
STATE_RGB = {0: (0x8C, 0x8C, 0x8C), 1: (0x1F, 0x77, 0xB4), 2: (0xFF, 0x7F, 0x0E), 3: (0x2C, 0xA0, 0x2C),
             4: (0xD6, 0x27, 0x28)}


class Fly:
    """The flight as its own process, stdout read on a thread (the URL comes first)."""

    def __init__(self, out: Path, *extra: str) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "dgf_mav.cli", "fly", str(MISSIONS / "two_holes.yaml"), "--n", str(N),
             "--time-scale", "1.5", "--view", "127.0.0.1:0", "--out", str(out), "--quiet", *extra],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT,
            env=dict(os.environ, PYTHONUNBUFFERED="1"))
        self.lines: queue.Queue[str] = queue.Queue()
        self.output: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:  # type: ignore[union-attr]
            self.output.append(line)
            self.lines.put(line)

    def url(self, timeout: float = 60) -> str:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.5)
            except queue.Empty:
                if self.proc.poll() is not None:
                    break
                continue
            if line.startswith("view: http://"):
                return line.split()[1]
        raise AssertionError("no view URL printed: " + "".join(self.output)[-2000:])

    def wait(self, timeout: float) -> int:
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            raise AssertionError("fly did not end: " + "".join(self.output)[-2000:]) from None

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


def state(browser: Any) -> dict | None:
    return js(browser, "dgfView.state")


def flying(browser: Any) -> bool:
    s = state(browser)
    return bool(s and s["phase"] == "dgf" and not s["paused"] and s["t"] > 1.0)


def colours_match_states(browser: Any) -> list[int]:
    """Read the frame and the canvas in one script (no redraw in between); return the states."""
    data = browser.execute_script("""
        const c = document.getElementById('map'), d = window.devicePixelRatio || 1, g = c.getContext('2d');
        return dgfView.state.vehicles.map(v => { const p = dgfView.toScreen(v.q);
            return [v.state, Array.from(g.getImageData(Math.round(p[0] * d), Math.round(p[1] * d), 1, 1).data)]; });""")
    for st, rgba in data:
        assert max(abs(a - b) for a, b in zip(rgba[:3], STATE_RGB[st])) <= 40, (st, rgba)
    return [st for st, _ in data]


def test_live_page_follows_a_mock_flight_and_flies_it(browser: Any, tmp_path: Path) -> None:
    fly = Fly(tmp_path / "rec")
    shown: list[dict] = []  # page states of the DGF phase, to hold against the record afterwards

    def look() -> dict:
        s = state(browser)
        if s and s["phase"] == "dgf" and not s["paused"]:
            shown.append(s)
        return s

    def detail() -> Any:
        s = state(browser) or {}
        return {k: s.get(k) for k in ("phase", "paused", "t")} | {"commands": js(browser, "dgfView.commandResults"),
                                                                 "connected": js(browser, "dgfView.connected"),
                                                                 "fly_exit": fly.proc.poll(),
                                                                 "fly_output": "".join(fly.output)[-1500:]}

    try:
        url = fly.url()
        assert url.startswith("http://127.0.0.1:")
        browser.get(url)
        wait_for(lambda: js(browser, "dgfView.connected"), 30, "the WebSocket")
        assert js(browser, "document.getElementById('ops').hidden") is False  # buttons on a writable view
        wait_for(lambda: state(browser) and len(state(browser)["vehicles"]) == N, 60, f"{N} vehicles")
        wait_for(lambda: flying(browser), 90, "the DGF phase", detail=detail)

        # N vehicles appear and move; what is drawn at each is its state's colour
        first = np.array([v["q"] for v in look()["vehicles"]])
        colours_match_states(browser)
        wait_for(lambda: np.linalg.norm(np.array([v["q"] for v in look()["vehicles"]]) - first, axis=1).min() > 0.5,
                 30, "the swarm to move", detail=detail)
        assert js(browser, "document.querySelectorAll('#vehicles tbody tr').length") == N

        # pause from the page: the swarm comes to rest and the mission clock stops
        browser.find_element("id", "btn-pause").click()
        wait_for(lambda: state(browser)["paused"], 20, "the pause", detail=detail)
        settled: list[dict] = []

        def at_rest() -> bool:  # vehicles moving at the pause brake and settle onto their hold points
            s = state(browser)
            if not all(math.hypot(*v["p"]) < 0.1 for v in s["vehicles"]):
                settled.clear()
                return False
            settled.append(s)
            return len(settled) >= 2 and math.dist(settled[0]["vehicles"][0]["q"], s["vehicles"][0]["q"]) < 0.2

        wait_for(at_rest, 40, "the swarm at rest", every=0.5,
                 detail=lambda: [(v["id"], v["p"], v["active"]) for v in state(browser)["vehicles"]] + [detail()])
        held = state(browser)
        time.sleep(2.0)
        later = state(browser)
        assert later["paused"] and later["t"] == held["t"]
        drift = max(math.dist(a["q"], b["q"]) for a, b in zip(held["vehicles"], later["vehicles"]))
        assert drift < 0.5

        # a reload (the browser went away and came back) gets the live state again
        browser.refresh()
        wait_for(lambda: js(browser, "dgfView.connected && dgfView.state && dgfView.state.paused"), 30,
                 "the live (paused) state after the reload", detail=detail)
        assert js(browser, "dgfView.events.some(e => e.kind === 'pause')")  # the recent log came back too
        assert js(browser, "dgfView.connects") == 1 and js(browser, "dgfView.trails.length") == N

        # resume: the swarm flies on, states change (a queue forms or the passage is granted)
        browser.find_element("id", "btn-resume").click()
        wait_for(lambda: not state(browser)["paused"] and state(browser)["t"] > held["t"] + 0.5, 30, "resume",
                 detail=detail)
        initial = set(int(v) for v in np.unique([v["state"] for v in held["vehicles"]]))
        seen: set[int] = set()

        def game_visible() -> bool:
            look()
            seen.update(colours_match_states(browser))
            return bool(seen & {3, 4})  # waiting (S4) or passing (S3), drawn in its colour

        wait_for(game_visible, 60, "a queue or a passage", every=0.2, detail=detail)
        assert seen - initial
        # abort from the page (two clicks: the button asks for confirmation)
        browser.find_element("id", "btn-abort").click()
        browser.find_element("id", "btn-abort").click()
        wait_for(lambda: js(browser, "dgfView.ended"), 60, "the end of the flight on the page", detail=detail)
        assert "aborted" in js(browser, "document.getElementById('banner').textContent")
        code = fly.wait(60)
    finally:
        fly.kill()
    output = "".join(fly.output)
    assert code == 1, output[-2000:]  # ran, did not succeed: aborted
    metrics = json.loads((tmp_path / "rec" / "metrics.json").read_text())
    assert metrics["aborted"] == "operator"
    events = [json.loads(line) for line in (tmp_path / "rec" / "events.jsonl").read_text().splitlines()]
    commands = [e["command"] for e in events if e["kind"] == "command"]
    assert commands == ["pause", "resume", "abort"]  # the page went through Flight.command
    hold = [e for e in events if e["kind"] == "hold"]
    assert hold and hold[-1]["vehicles"] == N  # the safe stop: every vehicle into Hold

    # what the page showed at t is what the record holds at t
    rec = read_record(tmp_path / "rec")
    checked = 0
    for s in shown:
        k = int(np.argmin(np.abs(rec.t - s["t"])))
        if abs(rec.t[k] - s["t"]) > 1e-3:
            continue
        q = np.array([v["q"] for v in s["vehicles"]])
        assert np.allclose(q, rec.q[k], atol=2e-3)
        assert [v["state"] for v in s["vehicles"]] == rec.state[k].tolist()
        for h, name in enumerate(rec.hole_names):
            assert s["passage"][name]["passed"] == int(((rec.hole[k] == h) & rec.through[k]).sum())
        checked += 1
    assert checked >= 3, f"only {checked} of {len(shown)} page states had a record row"


class ThreadedView:
    """A live view with no flight behind it, fed by the test, in its own thread and loop."""

    def __init__(self, access: Any) -> None:
        import asyncio

        from dgf_mav.mission import load_mission
        from dgf_mav.view import LiveHub, ViewServer

        self.loop = asyncio.new_event_loop()
        self.hub = LiveHub(load_mission(MISSIONS / "two_holes.yaml"))
        self.server = ViewServer(access, hub=self.hub)
        ready = threading.Event()

        async def start() -> None:
            await self.hub.__aenter__()
            await self.server.start()
            ready.set()

        threading.Thread(target=self.loop.run_forever, daemon=True).start()
        asyncio.run_coroutine_threadsafe(start(), self.loop)
        assert ready.wait(20)

    def feed(self, snapshot: dict) -> None:
        self.loop.call_soon_threadsafe(self.hub.on_state, snapshot)

    def close(self) -> None:
        import asyncio

        async def stop() -> None:
            await self.hub.close()
            await self.server.close()

        asyncio.run_coroutine_threadsafe(stop(), self.loop).result(20)
        self.loop.call_soon_threadsafe(self.loop.stop)


def test_readonly_page_has_no_buttons_and_its_commands_are_refused(browser: Any) -> None:
    from dgf_mav.view import Access, Bind

    view = ThreadedView(Access.make(Bind("127.0.0.1", 0), readonly=True))
    try:
        view.feed({"t": 1.0, "phase": "dgf", "paused": False, "n": 2, "holes": ["A", "B"],
                   "vehicles": [{"id": i, "q": [10.0 * i, 0.0], "alt": 10.0, "p": [0.0, 1.0], "state": 1,
                                 "hole": "A", "passed": False, "active": True} for i in range(2)]})
        browser.get(view.server.url)
        wait_for(lambda: js(browser, "dgfView.state && dgfView.state.vehicles.length") == 2, 20, "the frame")
        assert js(browser, "document.getElementById('ops').hidden") is True
        browser.execute_script("dgfView.command('abort')")  # a page that tries anyway
        wait_for(lambda: js(browser, "dgfView.commandResults.length"), 10, "the answer")
        assert js(browser, "dgfView.commandResults[0].status") == 403
        assert view.hub.stats.commands == 0 and view.hub.stats.commands_refused == 1
    finally:
        view.close()
