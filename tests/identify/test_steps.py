"""The step figures: the mean step agrees with the per-step figures on a noiseless vehicle and
sees through noise that moves one vehicle's stop time by seconds."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dgf_mav.identify.script import short_script
from dgf_mav.identify.steps import mean_step_figures, step_figures, summarise
from mock_autopilot.response import load_response
from tests.identify.drive import drive

pytestmark = pytest.mark.cpu_bound  # steps the physics directly: no socket, no clock


@pytest.mark.parametrize("name", ["px4_sih", "ardupilot_copter"])
def test_the_mean_step_of_a_noiseless_vehicle_is_its_steps(name: str) -> None:
    rec = drive(short_script(), load_response(name))
    each, mean = summarise(step_figures(rec, 2.0)), mean_step_figures([rec], 2.0)
    assert mean["steps"] == each["steps"] == 2
    # The per-step figures take the first 50 Hz sample past the level; the mean interpolates.
    for key in ("t63_s", "t90_s", "stop_s"):
        assert mean[key] is not None and abs(mean[key] - each[key]) <= 0.03, (key, mean, each)
    assert abs(mean["reached_ms"] - each["reached_ms"]) <= 0.005


def test_the_mean_step_averages_out_independent_wander() -> None:
    """Four vehicles with a slow sideways wander of their own: one vehicle's stop time can be
    anything (its speed stays above 0.2 m/s), the mean step's stays near the true one."""
    clean = drive(short_script(), load_response("px4_sih"))
    truth = mean_step_figures([clean])["stop_s"]
    rng = np.random.default_rng(3)
    noisy = []
    for _ in range(4):
        meas = clean.meas.copy()
        t = meas[:, 0]
        phase, freq = rng.uniform(0, 2 * np.pi), rng.uniform(0.25, 0.4)
        meas[:, 5] += 0.25 * np.sin(2 * np.pi * freq * t + phase)  # east: across the north steps
        noisy.append(dataclasses.replace(clean, meas=meas))
    lone = [summarise(step_figures(rec, 2.0))["stop_s"] for rec in noisy]
    mean = mean_step_figures(noisy)["stop_s"]
    assert mean is not None and abs(mean - truth) <= 0.15 * truth, (mean, truth, lone)
    assert any(s is None or abs(s - truth) > 0.15 * truth for s in lone), (lone, truth)
