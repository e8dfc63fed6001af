"""The SITL tier: tests that fly real PX4 / ArduCopter SITL through the product's own launcher.

Where the builds are comes from ``DGF_PX4_SITL`` / ``DGF_ARDUPILOT_SITL`` (the folders
``dgf-mav sitl`` takes). A test marked ``@pytest.mark.sitl("px4", ...)`` is skipped, with the
reason, when a folder it needs is not set, so the README's test command passes for a user
without SITL; when ``CI`` is set a missing folder is a failure instead (``.ci/run`` always
unpacks both, so a skip there would hide a broken tier).

Swarms are expensive (a PX4 instance boots in seconds, a cold ArduCopter needs 30-45 s
before GUIDED), and every swarm uses the same UDP ports (14540 + i), so one session-wide
:class:`SwarmManager` keeps at most one ``dgf-mav sitl`` running and hands it to every test
that asks for the same thing; asking for another swarm stops the current one first. A test
that leaves its swarm in a state others cannot use (a failsafe landing) calls ``discard``.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
MISSIONS = REPO / "missions"
ENV = {"px4": "DGF_PX4_SITL", "ardupilot": "DGF_ARDUPILOT_SITL"}
START_TIMEOUT_S = 180.0


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    here = Path(__file__).parent
    for item in items:
        if here in Path(str(item.fspath)).parents and item.get_closest_marker("sitl") is None:
            item.add_marker(pytest.mark.sitl())


@pytest.fixture(autouse=True)
def _sitl_builds_present(request: pytest.FixtureRequest) -> None:
    marker = request.node.get_closest_marker("sitl")
    if marker is None:
        return
    missing = [ENV[ap] for ap in marker.args if not os.environ.get(ENV[ap])]
    if missing:
        reason = f"real SITL not given: set {' and '.join(missing)} to the unpacked build folder(s)"
        if os.environ.get("CI"):
            pytest.fail(f"{reason} (CI is set: the SITL tier must run)")
        pytest.skip(reason)


def dgf(*args: str) -> list[str]:
    return [sys.executable, "-m", "dgf_mav", *args]


def source_flags(autopilots: str) -> list[str]:
    """``--px4 DIR`` / ``--ardupilot DIR`` for the autopilots named in ``autopilots``."""
    flags = []
    for ap, var in ENV.items():
        if ap in autopilots and os.environ.get(var):
            flags += [f"--{ap}", os.environ[var]]
    return flags


@dataclass
class RunningSwarm:
    """A ``dgf-mav sitl`` process that printed ``ready:``."""

    key: tuple
    process: subprocess.Popen
    out_dir: Path
    url: str
    count: int
    lines: list[str] = field(default_factory=list)

    @property
    def ports(self) -> list[int]:
        return [14540 + i for i in range(self.count)]

    def alive(self) -> bool:
        return self.process.poll() is None

    def instance_pids(self) -> list[int]:
        """Live processes whose working folder is one of this swarm's instance folders."""
        return pids_under(self.out_dir)

    def stop(self, timeout: float = 30.0) -> int:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
        try:
            return self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            self.process.kill()
            return self.process.wait()


def pids_under(folder: Path) -> list[int]:
    """Pids of live (not zombie) processes whose cwd is inside ``folder`` (found by folder, not name)."""
    root = str(folder.resolve())
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cwd = os.readlink(entry / "cwd")
            state = (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z" and (cwd == root or cwd.startswith(root + os.sep)):
            out.append(int(entry.name))
    return out


def start_launcher(mission: Path, autopilots: str, count: int, out_dir: Path, *, speedup: float = 1.0,
                   timeout: float = START_TIMEOUT_S) -> RunningSwarm:
    args = dgf("sitl", str(mission), *source_flags(autopilots), "--autopilot", autopilots, "--count", str(count),
               "--out", str(out_dir))
    if speedup != 1.0:
        args += ["--speedup", f"{speedup:g}"]
    proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, cwd=REPO)
    lines: list[str] = []
    try:
        return _wait_ready(proc, lines, (str(mission), autopilots, count, speedup), out_dir, count, timeout)
    except BaseException:
        if proc.poll() is None:  # never leave a launcher (and its swarm) behind a failed start
            proc.terminate()
            try:
                proc.wait(30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        raise


def _wait_ready(proc: subprocess.Popen, lines: list[str], key: tuple, out_dir: Path, count: int,
                timeout: float) -> RunningSwarm:
    assert proc.stdout is not None
    os.set_blocking(proc.stdout.fileno(), False)
    deadline = time.monotonic() + timeout
    buf = ""
    while time.monotonic() < deadline:
        chunk = proc.stdout.read()  # binary, non-blocking: None when nothing is there
        if chunk:
            buf += chunk.decode(errors="replace")
        while "\n" in buf:
            line, buf = buf.split("\n", 1)
            lines.append(line)
            if line.startswith("ready:"):
                url = line.split("--connect ", 1)[1].split()[0]
                return RunningSwarm(key, proc, out_dir, url, count, lines)
        if proc.poll() is not None and not chunk:
            pytest.fail(f"dgf-mav sitl exited with {proc.returncode}: {' | '.join(lines + [buf])}")
        time.sleep(0.1)
    pytest.fail(f"dgf-mav sitl not ready within {timeout:g} s: {' | '.join(lines)}")


class SwarmManager:
    """At most one SITL swarm at a time, shared by every test that asks for the same one."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.current: RunningSwarm | None = None
        self.started = 0

    def get(self, autopilots: str, count: int, mission: Path = MISSIONS / "two_holes.yaml", *,
            speedup: float = 1.0) -> RunningSwarm:
        key = (str(mission), autopilots, count, speedup)
        if self.current is not None and self.current.key == key and self.current.alive():
            return self.current
        self.release()
        self.started += 1
        out = self.root / f"swarm{self.started}-{autopilots.replace(':', '').replace(',', '-')}"
        self.current = start_launcher(mission, autopilots, count, out, speedup=speedup)
        return self.current

    def discard(self) -> None:
        """The current swarm is spent (a failsafe landed it): the next ``get`` starts afresh."""
        self.release()

    def release(self) -> None:
        if self.current is not None:
            self.current.stop()
            self.current = None


@pytest.fixture(scope="session")
def sitl_swarms(tmp_path_factory: pytest.TempPathFactory):
    manager = SwarmManager(tmp_path_factory.mktemp("sitl"))
    yield manager
    manager.release()


def fly(*args: str, timeout: float = 600.0) -> subprocess.CompletedProcess:
    """``dgf-mav fly ARGS`` to completion (bounded); output captured."""
    return subprocess.run(dgf("fly", *args), cwd=REPO, stdin=subprocess.DEVNULL, capture_output=True, text=True,
                          timeout=timeout)


def read_metrics(record: Path) -> dict:
    return json.loads((record / "metrics.json").read_text())


def metric_line(label: str, m: dict) -> str:
    """One line of the figures a SITL flight is judged by (printed with ``-s``, kept in the log)."""
    truth = m.get("truth") or {}
    loop = m.get("loop") or {}
    return (f"[sitl] {label}: success={m.get('success')} passed={m.get('passed')}/{m.get('n')} "
            f"passage={m.get('passage_time_s')} s min_pair_ekf={m.get('min_pair_distance_m')} "
            f"min_pair_truth={truth.get('min_pair_distance_m')} collisions={m.get('collisions')}"
            f"/{truth.get('collisions')} wall={m.get('wall_crashes')}/{truth.get('wall_crashes')} "
            f"max_speed={m.get('max_speed_ms')}/{truth.get('max_speed_ms')} "
            f"loop_p99={loop.get('cycle_ms_p99', loop.get('p99_ms'))} ms")


def start_fly(*args: str) -> subprocess.Popen:
    """``dgf-mav fly ARGS`` in the background (for aborts and kills); output to a pipe."""
    return subprocess.Popen(dgf("fly", *args), cwd=REPO, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def wait_for_event(record: Path, kind: str, timeout: float, proc: subprocess.Popen | None = None) -> dict:
    """The first event of ``kind`` in the record's events.jsonl, waiting up to ``timeout`` s."""
    path = record / "events.jsonl"
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists():
            for line in path.read_text(errors="replace").splitlines():
                try:
                    event = json.loads(line)
                except json.JSONDecodeError:
                    continue
                if event.get("kind") == kind:
                    return event
        if proc is not None and proc.poll() is not None:
            out = proc.stdout.read() if proc.stdout else ""
            pytest.fail(f"fly exited with {proc.returncode} before '{kind}': {out[-2000:]}")
        time.sleep(0.2)
    pytest.fail(f"no '{kind}' event in {path} within {timeout:g} s")


METRIC_KEYS = ("success", "passed", "passage_time_s", "min_pair_distance_m", "collisions", "wall_crashes",
               "max_hole_occupancy", "per_hole", "in_target", "max_speed_ms")


# Collision is closer than vehicle.width (2 m). The separation barrier keeps real flights at
# 4.1-4.7 m on truth (README); before it they came to 2.9-4.0 m. 3.5 m is the bar a tier
# flight must keep: it fails if the barrier stops working, and leaves room for the runs'
# spread on a busy 2-core host (the 4.0 m target is a benchmark figure).
MIN_PAIR_M = 3.5


def assert_flight_succeeded(m: dict, n: int) -> None:
    """Success judged on the simulator's truth: every UAV through a hole, 0 collisions, 0 wall
    contacts, at most one UAV per hole, no vehicle faster than max_speed + 10 %, and the pair
    distance at least ``MIN_PAIR_M``. Every metric present on both the estimates and truth.

    The separation *target* on real SITL is 4.0 m and more; what real PX4/ArduCopter reach
    is a benchmark figure (benchmarks/sitl_flights.py), not a pass/fail bar here."""
    from dgf_mav.mission import load_mission

    for key in METRIC_KEYS:
        assert key in m, f"metric {key} missing"
    truth = m.get("truth")
    assert truth is not None and m["judged_on"] == "truth", "no simulator truth recorded"
    for key in METRIC_KEYS:
        assert key in truth, f"truth metric {key} missing"
    max_speed = load_mission(MISSIONS / f"{m['mission']}.yaml").control.max_speed
    assert m["n"] == n and m["excluded"] == []
    assert truth["passed"] == n, truth
    assert truth["collisions"] == 0, truth
    assert truth["wall_crashes"] == 0, truth
    assert truth["max_hole_occupancy"] <= 1, truth
    assert truth["min_pair_distance_m"] >= MIN_PAIR_M, truth
    assert truth["max_speed_ms"] <= 1.1 * max_speed, truth
    assert m["success"] is True
