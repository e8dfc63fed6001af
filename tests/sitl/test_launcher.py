"""``dgf-mav sitl``: bad builds are one line and exit 2, a dying instance is named (exit 3), and
neither a stop nor a ``kill -9`` of the launcher leaves a process behind."""
from __future__ import annotations

import os
import signal
import stat
import subprocess
import time
from pathlib import Path

import pytest

from tests.sitl.conftest import MISSIONS, REPO, dgf, pids_under, start_launcher

MISSION = str(MISSIONS / "two_holes.yaml")


def _sitl(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run(dgf("sitl", MISSION, *args), cwd=REPO, capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL)


def _fake_px4(root: Path, script: str, *, executable: bool = True) -> Path:
    binary = root / "px4" / "bin" / "px4"
    binary.parent.mkdir(parents=True)
    (root / "px4" / "etc").mkdir()
    binary.write_text(script)
    if executable:
        binary.chmod(binary.stat().st_mode | stat.S_IXUSR)
    return root


def test_no_build_found_is_one_line_exit_2(tmp_path: Path) -> None:
    r = _sitl("--px4", str(tmp_path), "--out", str(tmp_path / "run"))
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "no px4 SITL build in" in r.stderr


def test_not_executable_binary_is_one_line_exit_2(tmp_path: Path) -> None:
    _fake_px4(tmp_path, "#!/bin/sh\nexit 0\n", executable=False)
    r = _sitl("--px4", str(tmp_path), "--count", "2", "--out", str(tmp_path / "run"))
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "is not an executable file" in r.stderr


def test_instance_dying_at_start_is_named_with_its_log_exit_3(tmp_path: Path, sitl_swarms) -> None:
    sitl_swarms.release()  # the launcher listens on 14540+i
    script = '#!/bin/sh\nif [ "$2" = 1 ]; then echo "ERROR [init] startup script failed: no rootfs"; exit 7; fi\nsleep 60\n'
    _fake_px4(tmp_path, script)
    out = tmp_path / "run"
    r = _sitl("--px4", str(tmp_path), "--count", "3", "--out", str(out))
    assert r.returncode == 3, r.stderr
    line = r.stderr.strip()
    assert "\n" not in line
    assert "px4 instance 1" in line and "code 7" in line and "startup script failed: no rootfs" in line
    assert pids_under(out) == []  # the two that still ran were stopped


@pytest.mark.sitl("px4", "ardupilot")
@pytest.mark.timeout(240)
def test_sigterm_then_kill9_leave_no_process(tmp_path: Path, sitl_swarms) -> None:
    sitl_swarms.release()
    swarm = start_launcher(MISSIONS / "two_holes.yaml", "px4,ardupilot", 2, tmp_path / "a")
    assert swarm.url == "udpin://0.0.0.0:14540-14541"
    assert len(swarm.instance_pids()) >= 2
    assert swarm.stop() == 0
    assert pids_under(tmp_path / "a") == []
    for sub in ("000-px4", "001-ardupilot"):  # each in its own folder, its log kept there
        assert (tmp_path / "a" / sub / "console.log").stat().st_size > 0

    swarm = start_launcher(MISSIONS / "two_holes.yaml", "px4,ardupilot", 2, tmp_path / "b")
    assert len(swarm.instance_pids()) >= 2
    os.kill(swarm.process.pid, signal.SIGKILL)
    swarm.process.wait()
    deadline = time.monotonic() + 30.0
    while pids_under(tmp_path / "b") and time.monotonic() < deadline:
        time.sleep(0.2)
    assert pids_under(tmp_path / "b") == []
