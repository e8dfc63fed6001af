"""``dgf-mav view RECORD_DIR`` in a real headless Chromium: the replay plays, seeks, and shows
what the record holds at that instant, also for a record cut short by a crash."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dgf_mav.record import read_record
from tests.view.browser import js, pixel, wait_for
from tests.view.conftest import ROOT

pytestmark = pytest.mark.timeout(120)
STATE_RGB = {0: (0x8C, 0x8C, 0x8C), 1: (0x1F, 0x77, 0xB4), 2: (0xFF, 0x7F, 0x0E), 3: (0x2C, 0xA0, 0x2C),
             4: (0xD6, 0x27, 0x28)}


@contextmanager
def serve(record: Path, *extra: str) -> Iterator[str]:
    proc = subprocess.Popen([sys.executable, "-m", "dgf_mav.cli", "view", str(record), "--bind", "127.0.0.1:0",
                             *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"))
    try:
        url = proc.stdout.readline().strip()  # type: ignore[union-attr]
        assert url.startswith("http://127.0.0.1:"), (url, proc.stderr.read() if proc.poll() is not None else "")
        yield url
    finally:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(15) == 0


def page_matches_record(driver: Any, rec: Any) -> float:
    """Assert the page's vehicles, states and passed counts are the record's row at the page's t."""
    state = js(driver, "dgfView.state")
    k = int(np.searchsorted(rec.t, state["t"] + 1e-6, side="right")) - 1
    assert abs(rec.t[k] - state["t"]) < 1e-3
    q = np.array([v["q"] for v in state["vehicles"]])
    assert np.allclose(q, rec.q[k], atol=2e-3)
    assert [v["state"] for v in state["vehicles"]] == rec.state[k].tolist()
    for h, name in enumerate(rec.hole_names):
        assert state["passage"][name]["passed"] == int(((rec.hole[k] == h) & rec.through[k]).sum())
    shown = js(driver, "document.getElementById('passed').textContent")
    assert shown == f"passed {int(rec.through[k].sum())}/{rec.n}"
    return float(state["t"])


def test_replay_shows_the_record_at_the_chosen_time_and_plays(browser: Any, sim_record: Path) -> None:
    rec = read_record(sim_record)
    with serve(sim_record) as url:
        browser.get(url)
        wait_for(lambda: js(browser, "dgfView.state && dgfView.state.vehicles.length"), 20, "the first frame")
        assert js(browser, "dgfView.mode") == "replay"
        assert js(browser, "document.getElementById('ops').hidden") is True  # a replay has no buttons
        assert len(js(browser, "dgfView.state.vehicles")) == rec.n
        assert page_matches_record(browser, rec) == pytest.approx(float(rec.t[0]))
        # the slider, as an operator drags it, to the middle of the passage
        t_mid = float(rec.t[len(rec.t) // 2])
        browser.execute_script("const s = document.getElementById('slider'); s.value = arguments[0];"
                               "s.dispatchEvent(new Event('input'));", t_mid)
        wait_for(lambda: abs(js(browser, "dgfView.state.t") - t_mid) < 0.06, 20, "the seek")
        page_matches_record(browser, rec)
        # what is drawn at each vehicle is its motion state's colour
        for v in js(browser, "dgfView.state.vehicles"):
            x, y = js(browser, f"dgfView.toScreen({v['q']})")
            got = pixel(browser, x, y)
            assert max(abs(a - b) for a, b in zip(got, STATE_RGB[v["state"]])) <= 40, (v, got)
        assert js(browser, "dgfView.events.length") == sum(1 for e in rec.events if e["t"] <= t_mid + 1e-9)
        # play at 16x from here: time advances and frames keep matching the record
        browser.execute_script("document.getElementById('speed').value = '16';"
                               "document.getElementById('speed').dispatchEvent(new Event('change'));"
                               "document.getElementById('play').click();")
        wait_for(lambda: js(browser, "dgfView.state.t") > t_mid + 5, 20, "playback to advance")
        browser.find_element("id", "play").click()  # pause
        wait_for(lambda: not js(browser, "dgfView.playing"), 5, "pause")
        wait_for(lambda: page_matches_record(browser, rec), 10, "a settled frame")  # last fetch may still land
        stopped = js(browser, "dgfView.state.t")
        assert js(browser, "dgfView.state.t") == stopped


def test_a_partial_record_replays_and_says_so(browser: Any, partial_record: Path) -> None:
    rec = read_record(partial_record)
    assert rec.partial and rec.metrics is None
    with serve(partial_record) as url:
        browser.get(url)
        wait_for(lambda: js(browser, "dgfView.state && dgfView.state.vehicles.length"), 20, "the first frame")
        assert "partial" in js(browser, "document.getElementById('partial').textContent")
        browser.execute_script("dgfView.seek(1e9)")
        wait_for(lambda: js(browser, "dgfView.state.phase") == "record ends", 20, "the end of the record")
        assert page_matches_record(browser, rec) == pytest.approx(float(rec.t[-1]), abs=1e-3)


def test_view_cli_refuses_bad_input_with_exit_2(tmp_path: Path, sim_record: Path) -> None:
    def run(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "dgf_mav.cli", "view", *args], capture_output=True, text=True,
                              cwd=ROOT, timeout=60)

    for args, needle in (((str(tmp_path),), "not a dgf-mav record"),
                         ((str(sim_record), "--bind", "0.0.0.0:0"), "--remote"),
                         ((str(sim_record), "--bind", "127.0.0.1:70000"), "port")):
        res = run(*args)
        assert res.returncode == 2 and needle in res.stderr and "Traceback" not in res.stderr, res.stderr
