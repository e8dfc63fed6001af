import time

from .conftest import MISSIONS, dgf_mav, free_udp_base


def test_bad_url_is_one_line_exit_2(tmp_path) -> None:
    out = dgf_mav("fly", str(MISSIONS / "two_holes.yaml"), "--connect", "udpin://0.0.0.0:99999", "--out", str(tmp_path))
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "99999" in lines[0] and "Traceback" not in out.stderr


def test_silent_endpoint_is_one_line_exit_3_within_the_timeout(tmp_path) -> None:
    base = free_udp_base(2)
    url = f"udpin://127.0.0.1:{base}-{base + 1}"
    started = time.monotonic()
    out = dgf_mav("fly", str(MISSIONS / "two_holes.yaml"), "--n", "2", "--connect", url, "--ready-timeout", "2",
                  "--out", str(tmp_path / "run"), "--quiet", timeout=60)
    elapsed = time.monotonic() - started
    assert out.returncode == 3, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert "no MAVLink from 2 of 2 vehicles within 2 s" in lines[0]
    assert f"udpin://127.0.0.1:{base}" in lines[0] and f"udpin://127.0.0.1:{base + 1}" in lines[0]
    assert elapsed < 50  # the 2 s timeout, plus interpreter start-up on a slow machine
    assert (tmp_path / "run" / "metrics.json").exists()  # the record is written even so


def test_port_in_use_is_a_link_error(tmp_path) -> None:
    import socket

    base = free_udp_base(1)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", base))
        out = dgf_mav("fly", str(MISSIONS / "two_holes.yaml"), "--n", "1", "--connect", f"udpin://127.0.0.1:{base}",
                      "--ready-timeout", "2", "--out", str(tmp_path), "--quiet", timeout=60)
    assert out.returncode == 3
    assert "cannot listen" in out.stderr and len(out.stderr.strip().splitlines()) == 1


def test_connect_count_must_match_n(tmp_path) -> None:
    out = dgf_mav("fly", str(MISSIONS / "two_holes.yaml"), "--n", "3", "--connect", "udpin://127.0.0.1:30000-30001",
                  "--out", str(tmp_path))
    assert out.returncode == 2 and "--n 3 but 2" in out.stderr


def test_bad_mock_estimate_error_is_one_line_exit_2_before_anything_starts(tmp_path) -> None:
    res = dgf_mav("fly", str(MISSIONS / "two_holes.yaml"), "--mock-estimate-error", "0.2", "--out", str(tmp_path / "r"))
    assert res.returncode == 2
    assert res.stderr.strip().count("\n") == 0 and "--mock-estimate-error" in res.stderr, res.stderr
    assert not (tmp_path / "r").exists()
