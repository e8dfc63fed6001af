"""The mock against the real autopilot it imitates: the same step script, live on both.

Each autopilot (PX4 SIH, ArduCopter SITL) flies the 2 m/s steps of the excitation script
through the product's identification flight; the mock with that firmware's default response
profile flies the same script over UDP. The acceptance figures (issue "Fidelity"): RMS of
the velocity difference over the steps and their stops <= 0.15 m/s, time to 63 % and stop
time within 20 %, speed reached within 0.1 m/s. The real vehicle comes from the tier's
launcher fixture (one instance, booted at the mission's first spawn point), sped up (PX4 SIH
runs in lockstep, so its response in its own seconds is the same at 3x: three runs here gave
63 % at 0.925-0.938 s, 1.848-1.850 m/s, stop 9.11-9.23 s), which keeps both in CI.
"""
from __future__ import annotations

import asyncio

import numpy as np
import pytest

from dgf_mav.identify.flyer import IdentifyOptions, fly_script
from dgf_mav.identify.record import IdRecord
from dgf_mav.identify.script import AXES, short_script
from dgf_mav.identify.steps import step_figures, summarise
from dgf_mav.link.urls import Endpoint, parse_urls
from mock_autopilot.autopilot import BootTiming
from mock_autopilot.swarm import MockSwarm
from tests.ground.conftest import free_udp_base

pytestmark = pytest.mark.timeout(600)
MOCK_SCALE = 4.0
SPEEDUP = {"px4": 3.0, "ardupilot": 4.0}  # one instance: a third and a fifth of a core


def _real(autopilot: str, sitl_swarms) -> IdRecord:
    swarm = sitl_swarms.get(autopilot, 1, speedup=SPEEDUP[autopilot])
    try:
        opt = IdentifyOptions(ready_timeout_s=180.0, land=True, time_scale=SPEEDUP[autopilot])
        return asyncio.run(fly_script(parse_urls([swarm.url]), short_script(), opt, progress=print))[0]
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
        out.append(np.column_stack([np.interp(t0 + grid, rec.meas[:, 0], rec.meas[:, 4 + c]) for c in (0, 1)]))
    return np.array(out)


def velocity_rms(real: IdRecord, mock: IdRecord) -> float:
    script = short_script()
    grid = np.arange(0.0, script.segments[0].duration + script.segments[1].duration, 0.05)
    a, b = _step_traces(real, grid), _step_traces(mock, grid)
    assert a.shape == b.shape and len(a) == 2, (a.shape, b.shape)
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=2))))


@pytest.mark.parametrize("autopilot", [pytest.param("px4", marks=pytest.mark.sitl("px4")),
                                       pytest.param("ardupilot", marks=pytest.mark.sitl("ardupilot"))])
def test_mock_matches_the_real_autopilot_on_the_step_script(autopilot: str, sitl_swarms) -> None:
    real = _real(autopilot, sitl_swarms)
    mock = asyncio.run(_mock(autopilot))
    r, m = summarise(step_figures(real, 2.0)), summarise(step_figures(mock, 2.0))
    rms = velocity_rms(real, mock)
    print(f"{autopilot}: real {r}, mock {m}, RMS {rms:.3f} m/s")
    assert rms <= 0.15, (rms, r, m)
    assert abs(m["t63_s"] - r["t63_s"]) <= 0.2 * r["t63_s"], (r, m)
    assert abs(m["stop_s"] - r["stop_s"]) <= 0.2 * r["stop_s"], (r, m)
    assert abs(m["reached_ms"] - r["reached_ms"]) <= 0.1, (r, m)
    assert AXES["north"] == 0  # the script steps north: the traces compare like with like
