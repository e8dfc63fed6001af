"""The mock against the real autopilot it imitates: the same step script, live on both.

Each autopilot (PX4 SIH, ArduCopter SITL) flies the 2 m/s steps of the excitation script
through the product's identification flight; the mock with that firmware's default response
profile flies the same script over UDP. The acceptance figures (issue "Fidelity"): RMS of
the velocity difference over the steps and their stops <= 0.15 m/s, time to 63 % and stop
time within 20 %, speed reached within 0.1 m/s. The real vehicles come from the tier's
launcher fixture (booted at the mission's spawn points), sped up (PX4 SIH runs in lockstep,
so its response in its own seconds is the same at 3x: three runs here gave 63 % at
0.925-0.938 s, 1.848-1.850 m/s), which keeps both in CI.

Judged on the velocity the vehicle reports (what the profile models and the controller flies
on). One PX4 SIH is not a stable reference for the stop time: its stop ends in a slow tail
that crosses 0.2 m/s at ~0.03 m/s per second while its estimated velocity is off by
0.13-0.29 m/s for seconds at a time, so one vehicle's two steps gave 6.3 to 9.2 s from run to
run (the simulator's truth is worse: a lateral wander of 0.3-0.6 m/s that never lets the
speed fall below 0.2). So three PX4 fly the script at once, and their six steps are averaged.
"""
from __future__ import annotations

import asyncio

import numpy as np
import pytest

from dgf_mav.identify.flyer import IdentifyOptions, fly_script
from dgf_mav.identify.record import IdRecord
from dgf_mav.identify.script import AXES, short_script
from dgf_mav.identify.steps import mean_step_figures, step_figures, summarise
from dgf_mav.link.urls import Endpoint, parse_urls
from mock_autopilot.autopilot import BootTiming
from mock_autopilot.swarm import MockSwarm
from tests.ground.conftest import free_udp_base

pytestmark = pytest.mark.timeout(600)
MOCK_SCALE = 4.0
SPEEDUP = {"px4": 3.0, "ardupilot": 4.0}
COUNT = {"px4": 3, "ardupilot": 1}  # about one core and a fifth of one
STAGGER_S = 7.3  # mission s between the vehicles' script starts (their noise is the same sequence)


def _real(autopilot: str, sitl_swarms) -> list[IdRecord]:
    swarm = sitl_swarms.get(autopilot, COUNT[autopilot], speedup=SPEEDUP[autopilot])
    try:
        opt = IdentifyOptions(ready_timeout_s=180.0, land=True, time_scale=SPEEDUP[autopilot], stagger_s=STAGGER_S)
        return asyncio.run(fly_script(parse_urls([swarm.url]), short_script(), opt, progress=print))
    finally:
        sitl_swarms.discard()  # it has flown: the next test gets a fresh vehicle on the ground


async def _mock(autopilot: str) -> IdRecord:
    base = free_udp_base(1)
    swarm = MockSwarm(count=1, base_port=base, local_port_base=base + 1, time_scale=MOCK_SCALE, autopilot=autopilot,
                      boot=BootTiming(telemetry=0.5, heartbeat=1.0, ready=3.0))
    async with swarm:
        opt = IdentifyOptions(time_scale=MOCK_SCALE, ready_timeout_s=60.0)
        recs = await fly_script([Endpoint("udpin", "127.0.0.1", base)], short_script(), opt, progress=lambda m: None)
    return recs[0]


def _step_traces(rec: IdRecord, grid: np.ndarray) -> np.ndarray:
    """Horizontal velocity on ``grid`` seconds after each 2 m/s step starts (step + its stop)."""
    seg = rec.sp[:, 7].astype(int)
    out = []
    for k, label in enumerate(rec.labels):
        parts = label.split()
        if parts[2:] != ["step"] or parts[1] == "stop":
            continue
        t0 = rec.sp[seg == k][0, 0]
        t, vel = rec.velocity("estimate")
        out.append(np.column_stack([np.interp(t0 + grid, t, vel[:, c]) for c in (0, 1)]))
    return np.array(out)


def step_grid() -> tuple[np.ndarray, float]:
    """Seconds after a step starts over the step and its stop, and the step's length."""
    script = short_script()
    step_s = script.segments[0].duration
    return np.arange(0.0, step_s + script.segments[1].duration, 0.05), step_s


def velocity_rms(real: list[IdRecord], mock: IdRecord, *, each: bool = False) -> float:
    """RMS of the difference between the real vehicles' mean step trace and the mock's (``each``:
    every real vehicle's own traces against the mock's).

    Why the mean: each PX4 SIH vehicle reports a velocity that wanders 0.07-0.14 m/s (RMS)
    across the step with ~3 s correlation, which the mock (no estimator error) does not; one
    vehicle's own RMS measured that noise as much as the response (0.11-0.16 m/s from run to
    run, once over the limit in CI). The instances are clones with one sensor-noise sequence:
    flown in step, their cross-axis wander correlated 0.75-0.90 and the mean was no better
    than one vehicle (0.134 against 0.134). Staggered by ``STAGGER_S`` the correlation fell to
    0.4-0.65 and the mean trace to 0.080 m/s (each vehicle 0.119): the mean is the autopilot's
    response with most of its noise averaged out, as the step figures are averaged."""
    grid, _ = step_grid()
    b = _step_traces(mock, grid)
    a = np.array([_step_traces(rec, grid) for rec in real])
    assert a.shape[1:] == b.shape and len(b) == 2, (a.shape, b.shape)
    diff = a - b[None] if each else a.mean(axis=0) - b
    return float(np.sqrt(np.mean(np.sum(diff ** 2, axis=-1))))


@pytest.mark.parametrize("autopilot", [pytest.param("px4", marks=pytest.mark.sitl("px4")),
                                       pytest.param("ardupilot", marks=pytest.mark.sitl("ardupilot"))])
def test_mock_matches_the_real_autopilot_on_the_step_script(autopilot: str, sitl_swarms) -> None:
    real = _real(autopilot, sitl_swarms)
    mock = asyncio.run(_mock(autopilot))
    assert len(real) == COUNT[autopilot] and all(len(rec.truth) > 100 for rec in real)  # truth recorded too
    each = [summarise(step_figures(rec, 2.0)) for rec in real]
    r, m = mean_step_figures(real), mean_step_figures([mock])  # the mean step: see velocity_rms
    rms, rms_each = velocity_rms(real, mock), velocity_rms(real, mock, each=True)
    print(f"{autopilot}: real mean step {r} (each vehicle {each}), mock {m} ({summarise(step_figures(mock, 2.0))}), "
          f"RMS {rms:.3f} m/s (each vehicle's own {rms_each:.3f})")
    assert rms <= 0.15, (rms, rms_each, r, m)
    assert r["stop_s"] is not None and m["stop_s"] is not None, (r, m)
    assert abs(m["t63_s"] - r["t63_s"]) <= 0.2 * r["t63_s"], (r, m)
    assert abs(m["stop_s"] - r["stop_s"]) <= 0.2 * r["stop_s"], (r, m)
    assert abs(m["reached_ms"] - r["reached_ms"]) <= 0.1, (r, m)
    assert AXES["north"] == 0  # the script steps north: the traces compare like with like
