"""``kill -9`` of ``dgf-mav fly``: the partial record and tlog stay readable, the mock child exits."""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dgf_mav.record import read_record

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[2]
KEY = "a5" * 32


def _children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        text = (task / "children").read_text().split()
        out += [int(x) for x in text]
    return out


def _running(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ("Z", "X")


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux /proc")
def test_sigkill_mid_flight_leaves_a_readable_record_and_no_orphan_mock(tmp_path) -> None:
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "dgf_mav.cli", "fly", str(ROOT / "missions" / "two_holes.yaml"),
                             "--time-scale", "4", "--out", str(out), "--quiet", "--signing-key", KEY],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        samples = out / "samples.bin"
        # mid-flight: the DGF phase has written rows for a while
        while not (samples.exists() and samples.stat().st_size > 200_000):
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "no DGF rows within 120 s"
            time.sleep(0.2)
        mocks = _children(proc.pid)
        assert mocks, "the embedded mock child was not found"
        time.sleep(1.5)  # past one flush period of both writers
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
    # the orphaned mock notices and exits on its own
    deadline = time.monotonic() + 20
    while any(_running(pid) for pid in mocks) and time.monotonic() < deadline:
        time.sleep(0.2)
    leftover = [pid for pid in mocks if _running(pid)]
    for pid in leftover:
        os.kill(pid, signal.SIGKILL)
    assert not leftover, "embedded mock outlived its SIGKILLed parent"

    rec = read_record(out)
    assert rec.partial and not (out / "metrics.json").exists()
    assert len(rec.samples) > 50 and rec.events
    kinds = {e["kind"] for e in rec.events}
    assert {"ready", "armed", "start"} <= kinds
    script = shutil.which("mavlogdump.py")
    cmd = [script] if script else [sys.executable, "-m", "pymavlink.tools.mavlogdump"]
    dump = subprocess.run(cmd + ["--types", "LOCAL_POSITION_NED,SET_POSITION_TARGET_LOCAL_NED", str(out / "flight.tlog")],
                          capture_output=True, text=True, timeout=120)
    lines = dump.stdout.splitlines()
    assert sum("LOCAL_POSITION_NED" in line for line in lines) > 100
    assert sum("SET_POSITION_TARGET_LOCAL_NED" in line for line in lines) > 100
    for path in out.iterdir():  # a signed flight: the key is in no file
        assert bytes.fromhex(KEY) not in path.read_bytes() and KEY.encode() not in path.read_bytes()
