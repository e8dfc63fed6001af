"""``dgf-mav identify`` end to end: the real CLI over real UDP against the mock autopilot.

The mock flies a known response profile, so what the fit finds can be checked against what
the vehicle really is; bad input and dead links must end in one line and the right exit code,
and a fence breach or Ctrl-C must leave the vehicle holding, with the partial record kept.
"""
from __future__ import annotations

import asyncio
import os
import signal
import sys
from pathlib import Path

import numpy as np
import pytest

from dgf_mav.identify.profile import load_profile
from dgf_mav.identify.record import load_record
from mock_autopilot.autopilot import BootTiming
from mock_autopilot.modes import LOITER
from mock_autopilot.response import load_response
from mock_autopilot.swarm import MockSwarm
from tests.ground.conftest import ROOT, dgf_mav, free_udp_base

SCALE = 2.0  # the mock shares two cores with the CLI and its fit: keep it light
pytestmark = pytest.mark.timeout(240)


def _swarm(base: int, profile: str = "px4_sih", estimate_error: str | None = None) -> MockSwarm:
    swarm = MockSwarm(count=1, base_port=base, local_port_base=base + 1, time_scale=SCALE,
                      boot=BootTiming(telemetry=0.5, heartbeat=1.0, ready=3.0), estimate_error=estimate_error)
    swarm.physics.set_response(0, load_response(profile))
    return swarm


async def _identify(*args: str) -> asyncio.subprocess.Process:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return await asyncio.create_subprocess_exec(
        sys.executable, "-m", "dgf_mav.cli", "identify", *args, cwd=ROOT, env=env,
        stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE)


@pytest.mark.long  # flies the step script (~90 s); the fence and Ctrl-C tests fly it too, briefly
async def test_identify_recovers_the_mock_vehicles_response(tmp_path: Path) -> None:
    base = free_udp_base(1)
    out = tmp_path / "id"
    async with _swarm(base):
        proc = await _identify(f"udpin://127.0.0.1:{base}", "--short", "--time-scale", str(SCALE),
                               "--out", str(out), "--ready-timeout", "30")
        stdout, stderr = await asyncio.wait_for(proc.communicate(), 200)
    text = stdout.decode()
    assert proc.returncode == 0, (text, stderr.decode())
    assert "RMS" in text and "2 m/s steps" in text
    fitted = load_profile(out / "profile-1.yaml")
    truth = load_profile("px4_sih").params
    # Only north steps were flown: the gain and the speed of the response are identifiable.
    assert abs(fitted.params.gain - truth.gain) <= 0.08, fitted.params
    assert fitted.fit["rms_2ms_steps_ms"] <= 0.1
    rec = load_record(out, "record-1")
    assert len(rec.sp) > 500 and len(rec.meas) > 1000 and rec.autopilot == "px4"


def test_bad_input_is_one_line_and_exit_2(tmp_path: Path) -> None:
    for args in (["identify"], ["identify", "bogus://x"], ["identify", "--from-record", str(tmp_path)],
                 ["identify", "udpin://0.0.0.0:14540", "--altitude", "50"], ["identify", "--speeds", "9"]):
        proc = dgf_mav(*args, timeout=60)
        assert proc.returncode == 2, (args, proc.stdout, proc.stderr)
        assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr


def test_no_vehicle_is_a_link_failure_exit_3() -> None:
    base = free_udp_base(1)
    proc = dgf_mav("identify", f"udpin://127.0.0.1:{base}", "--ready-timeout", "2", timeout=60)
    assert proc.returncode == 3, (proc.stdout, proc.stderr)
    assert "not ready" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


async def test_leaving_the_fence_stops_the_script_and_holds(tmp_path: Path) -> None:
    base = free_udp_base(1)
    out = tmp_path / "id"
    async with _swarm(base) as swarm:
        proc = await _identify(f"udpin://127.0.0.1:{base}", "--short", "--fence", "5", "--time-scale", str(SCALE),
                               "--out", str(out))
        stdout, stderr = await asyncio.wait_for(proc.communicate(), 120)
        await swarm.wait_for(lambda: swarm.state(0).mode == LOITER, timeout=10, what="hold")
        assert swarm.state(0).armed
    assert proc.returncode == 1, (stdout.decode(), stderr.decode())
    assert "fence" in stderr.decode() and len(stderr.decode().strip().splitlines()) == 1
    assert (out / "record-1-setpoints.csv").exists()


async def test_ctrl_c_holds_the_vehicle_and_keeps_the_partial_record(tmp_path: Path) -> None:
    """Also: a vehicle that streams its true state (here the mock with PX4 SIH's estimator
    error, like PX4 SIH itself) has that velocity recorded beside the estimate."""
    base = free_udp_base(1)
    out = tmp_path / "id"
    async with _swarm(base, estimate_error="px4_sih") as swarm:
        proc = await _identify(f"udpin://127.0.0.1:{base}", "--short", "--time-scale", str(SCALE),
                               "--out", str(out))
        lines: list[str] = []
        while not any("1/4" in line for line in lines):
            line = await asyncio.wait_for(proc.stdout.readline(), 90)
            assert line, ("identify ended early", lines)
            lines.append(line.decode())
        await asyncio.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = await asyncio.wait_for(proc.communicate(), 60)
        await swarm.wait_for(lambda: swarm.state(0).mode == LOITER, timeout=10, what="hold")
        assert swarm.state(0).armed
    assert proc.returncode == 1, (stdout.decode(), stderr.decode())
    assert "interrupted" in stderr.decode()
    rec = load_record(out, "record-1")
    assert len(rec.sp) > 10
    assert (out / "record-1-truth.csv").exists() and len(rec.truth) > 20
    t_est, v_est = rec.velocity("estimate")
    t_true, v_true = rec.velocity("best")
    assert t_true is not t_est and abs(t_true[0] - t_est[0]) < 5.0
    # The estimate is off the truth by the error model's velocity bias, not identical to it.
    off = np.interp(t_true, t_est, v_est[:, 0]) - v_true[:, 0]
    assert 0.01 < float(np.sqrt(np.mean(off ** 2))) < 1.0


@pytest.mark.cpu_bound
def test_several_vehicles_records_also_give_one_joint_profile(tmp_path: Path) -> None:
    """Two records of one airframe, each with its own estimator noise: besides a profile per
    vehicle, identify fits one over both, whose step figures are those of the mean step."""
    import dataclasses

    from dgf_mav.identify.script import short_script
    from tests.identify.drive import drive

    rng = np.random.default_rng(7)
    script = short_script(2.0, step_s=8.0, stop_s=6.0)  # short: three fits run on two cores
    for sysid in (1, 2):
        rec = drive(script, load_response("px4_sih"))
        meas = rec.meas.copy()
        meas[:, 4:6] += np.cumsum(rng.normal(0.0, 0.01, (len(meas), 2)), axis=0) * 0.2  # a slow wander
        dataclasses.replace(rec, sysid=sysid, meas=meas).save(tmp_path / "rec", f"record-{sysid}")
    proc = dgf_mav("identify", "--from-record", str(tmp_path / "rec"), "--out", str(tmp_path / "out"), timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "one fit over 2 vehicles' records" in proc.stdout, proc.stdout
    joint = load_profile(tmp_path / "out" / "profile-px4_sih-joint.yaml")
    truth = load_profile("px4_sih").params
    assert abs(joint.params.gain - truth.gain) <= 0.08, joint.params
    assert joint.steps["steps"] == 4 and joint.steps["stop_s"] is not None, joint.steps
    assert {p.name for p in (tmp_path / "out").glob("profile-*.yaml")} == {
        "profile-1.yaml", "profile-2.yaml", "profile-px4_sih-joint.yaml"}


@pytest.mark.cpu_bound
def test_the_loop_model_fit_recovers_the_vehicles_loop(tmp_path: Path) -> None:
    """``--model loop`` on a record of a vehicle that is a velocity PID on a draggy mass (the
    mock's PX4): the fit finds its drag, integrator and lag, and writes a loop-model profile
    that both the product and the mock read."""
    from tests.identify.drive import drive
    from dgf_mav.identify.script import short_script

    drive(short_script(2.0, step_s=10.0, stop_s=8.0), load_response("px4_sih")).save(tmp_path / "rec", "record-1")
    proc = dgf_mav("identify", "--from-record", str(tmp_path / "rec"), "--model", "loop",
                   "--out", str(tmp_path / "out"), timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "velocity loop P" in proc.stdout and "drag" in proc.stdout, proc.stdout
    path = tmp_path / "out" / "profile-1.yaml"
    fitted, truth = load_profile(path).params, load_profile("px4_sih").params
    assert fitted.is_loop and "model: delay+pid+drag" in path.read_text()
    assert abs(fitted.drag - truth.drag) <= 0.15 * truth.drag, fitted
    assert abs(fitted.loop_i - truth.loop_i) <= 0.2 * truth.loop_i, fitted
    assert abs(fitted.thrust_tau - truth.thrust_tau) <= 0.05, fitted
    assert load_response(str(path)).drag == pytest.approx(fitted.drag, abs=1e-4)


def test_identify_fits_the_loop_model_to_px4_and_two_modes_to_the_rest() -> None:
    from dgf_mav.cli.identify import model_for

    assert model_for("px4", "auto") == "loop" and model_for("ardupilot", "auto") == "modes"
    assert model_for("px4", "modes") == "modes" and model_for("ardupilot", "loop") == "loop"
