"""The mock stands alone: no import of dgf_mav, spawn points as data, one-line errors."""
from __future__ import annotations

import ast
import json
import socket
import subprocess
import sys
from pathlib import Path

import pymap3d
import pytest
from pymavlink.dialects.v20 import common as mavlink

REPO = Path(__file__).resolve().parents[2]
PACKAGE = REPO / "mock_autopilot"
# Runs the mock's CLI in an interpreter where ``import dgf_mav`` fails.
WITHOUT_DGF_MAV = ("import sys; sys.modules['dgf_mav'] = None; "
                   "from mock_autopilot.cli import main; sys.exit(main(sys.argv[1:]))")


def test_no_module_of_the_mock_imports_dgf_mav():
    for path in sorted(PACKAGE.glob("*.py")):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            assert not any(n == "dgf_mav" or n.startswith("dgf_mav.") for n in names), f"{path.name} imports {names}"


def test_every_module_imports_with_dgf_mav_unavailable():
    code = ("import sys, pkgutil, importlib; sys.modules['dgf_mav'] = None; import mock_autopilot; "
            "[importlib.import_module('mock_autopilot.' + m.name) for m in pkgutil.iter_modules(mock_autopilot.__path__) if m.name != '__main__']; "
            "print(sorted(k for k in sys.modules if k.startswith('dgf_mav')))")
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "['dgf_mav']"  # only the blocker itself


def _run(*args: str, timeout: float = 30) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", WITHOUT_DGF_MAV, *args], cwd=REPO, capture_output=True,
                          text=True, timeout=timeout)


def test_spawn_without_dgf_mav_is_a_one_line_error():
    out = _run("--spawn", str(REPO / "missions" / "two_holes.yaml"))
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "needs dgf-mav installed" in lines[0] and "--positions" in lines[0]


@pytest.mark.parametrize("content, message", [
    ("{}", "non-empty list"),
    ("[[0, 0], [1]]", "item 1 is not a [north, east] pair"),
    ('[[0, "a"]]', "non-numeric"),
    ("[[0, NaN]]", "non-finite"),
    ("[[0, 0], [", "does not parse"),
    ("[[0, 0], [6, 0]]", "2 positions for 3 vehicles"),
])
def test_bad_positions_file_is_a_one_line_exit_2(tmp_path, content, message):
    path = tmp_path / "p.json"
    path.write_text(content)
    out = _run("--positions", str(path), "--count", "3", "--no-gcs")
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mock-autopilot: error:") and message in lines[0], out.stderr


def test_positions_file_places_each_vehicle_about_the_origin(tmp_path, ports):
    positions = [[3.0, -4.0], [-10.0, 25.5]]
    path = tmp_path / "spawn.yaml"
    path.write_text("- [3.0, -4.0]\n- [-10.0, 25.5]\n")  # YAML; JSON is read the same way
    origin = (47.3, 8.5, 400.0)
    base, local = ports(2)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", base + 1))
    sock.settimeout(20)
    proc = subprocess.Popen([sys.executable, "-c", WITHOUT_DGF_MAV, "--positions", str(path), "--origin",
                             ",".join(map(str, origin)), "--base-port", str(base), "--local-port-base", str(local),
                             "--no-gcs"], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        parser = mavlink.MAVLink(None)
        gpi = None
        while gpi is None:
            data, _addr = sock.recvfrom(4096)
            for msg in parser.parse_buffer(data) or []:
                if msg.get_type() == "GLOBAL_POSITION_INT":
                    gpi = msg
        north, east, _ = pymap3d.geodetic2ned(gpi.lat / 1e7, gpi.lon / 1e7, origin[2], *origin)
        assert (north, east) == pytest.approx(tuple(positions[1]), abs=0.02)
    finally:
        sock.close()
        proc.terminate()
        out, err = proc.communicate(timeout=15)
    assert proc.returncode == 0, err
    assert json.loads(json.dumps(positions)) == positions
