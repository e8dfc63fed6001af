"""The response predictor against the mock's physics: better predictions, bounded adaptation.

The physics is stepped directly (deterministic); the predictor sees what the flight would:
telemetry samples at 50 Hz, the setpoints it was told were sent at 20 Hz.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from dgf_mav.flight.predictor import VelocityLagPredictor
from dgf_mav.flight.response_predictor import GAIN_MAX, GAIN_MIN, ResponsePredictor
from dgf_mav.identify.profile import load_profile
from dgf_mav.identify.script import standard_script
from mock_autopilot.response import load_response

from tests.identify.drive import hovering

pytestmark = pytest.mark.cpu_bound  # steps the physics directly: no socket, no clock

RATE = 200.0


def _fly(response, predictors, *, horizon: float = 0.3, corrupt: bool = False, duration: float | None = None):
    """Fly the standard script on the physics; squared position errors per predictor."""
    script = standard_script(step_s=8.0, stop_s=6.0, climb=0.0)
    ph = hovering(response, RATE)
    dt = 1.0 / RATE
    track: list[tuple[float, np.ndarray]] = []
    pending: list[tuple[int, float, np.ndarray]] = []
    errors = [[] for _ in predictors]
    v_prev = np.zeros(3)
    rng = np.random.default_rng(1)
    steps = int((duration or script.duration) * RATE)
    for k in range(steps):
        t = k * dt
        if k % 10 == 0:  # 20 Hz: sample, predict, command
            q, v = ph.pos.copy(), ph.vel.copy()
            if corrupt and rng.random() < 0.2:
                v = v + rng.normal(0.0, 8.0, size=v.shape)
            track.append((t, ph.pos[0, :2].copy()))
            # Scored only where the setpoint is known over the whole horizon (no change ahead).
            known = script.segment_at(t) == script.segment_at(t + horizon)
            for j, pred in enumerate(predictors):
                # The response predictor aims past the target by the vehicle's dead time
                # (when a setpoint sent now starts to act): ask it for the same instant.
                lag = float(pred.p["delay"][0]) if isinstance(pred, ResponsePredictor) and pred.n else 0.0
                qp, _ = pred.predict(q, v, np.array([t]), t + horizon - lag)
                if known:
                    pending.append((j, t + horizon, qp[0, :2]))
            v_sp, a_ff, _ = script.setpoint(t, v_prev)
            v_prev = v_sp
            ph.vel_sp[0], ph.acc_sp[0] = v_sp, a_ff
            for pred in predictors:
                pred.commanded(t, v_sp[None, :], a_ff[None, :])
        ph.step(dt)
    times = np.array([t for t, _ in track])
    pos = np.array([p for _, p in track])
    for j, t_target, qp in pending:
        if t_target < times[-1]:
            truth = np.array([np.interp(t_target, times, pos[:, c]) for c in (0, 1)])
            errors[j].append(float(np.sum((truth - qp) ** 2)))
    return [float(np.sqrt(np.mean(e))) for e in errors]


def test_profile_predictor_beats_the_old_lag_model_on_px4() -> None:
    px4 = load_profile("px4_sih").params
    new, old = _fly(load_response("px4_sih"), [ResponsePredictor(px4, adapt=False),
                                               VelocityLagPredictor(tau=0.2, a_max=5.0)])
    assert new < 0.5 * old, (new, old)


def test_gain_adapts_to_a_vehicle_that_falls_short_and_stays_bounded() -> None:
    truth = load_response("px4_sih")
    short = replace(truth, name="short", fast_gain=truth.fast_gain * 0.8, slow_gain=truth.slow_gain * 0.8)
    pred = ResponsePredictor(load_profile("px4_sih").params)
    _fly(short, [pred], duration=120.0)
    assert abs(float(pred.gain[0]) - 0.8) <= 0.08, pred.gain


def test_garbage_velocities_cannot_push_the_gain_out_of_bounds() -> None:
    pred = ResponsePredictor(load_profile("px4_sih").params)
    _fly(load_response("px4_sih"), [pred], corrupt=True, duration=120.0)
    assert GAIN_MIN <= float(pred.gain[0]) <= GAIN_MAX
    assert abs(float(pred.gain[0]) - 1.0) <= 0.15, pred.gain


def test_compensation_asks_px4_for_more_than_the_plain_law_early_in_a_step() -> None:
    pred = ResponsePredictor(load_profile("px4_sih").params, adapt=False)
    pred.commanded(0.0, np.array([[2.0, 0.0, 0.0]]))
    pred.predict(np.zeros((1, 3)), np.array([[2.0, 0.0, 0.0]]), np.array([0.0]), 0.05)
    v_sp = pred.compensate(np.array([[2.0, 0.0]]), np.zeros((1, 2)), 0.05)
    assert v_sp[0, 0] > 2.3  # the fast mode alone must be driven above the speed to hold it
    ardu = ResponsePredictor(load_profile("ardupilot_copter").params, adapt=False)
    ardu.commanded(0.0, np.array([[1.0, 0.0, 0.0]]))
    ardu.predict(np.zeros((1, 3)), np.array([[1.0, 0.0, 0.0]]), np.array([0.0]), 0.05)
    v_sp = ardu.compensate(np.array([[1.0, 0.0]]), np.array([[1.0, 0.0]]), 0.05)
    assert v_sp[0, 0] < 1.0 + 1.0 * 0.05  # it integrates the feed-forward itself: ask for less


def test_compensation_never_asks_for_more_speed_than_the_vehicle_has_while_braking() -> None:
    # With the feed-forward gain of the open-loop fit (1.14) the inverse kept v_sp at the
    # current speed and left the braking to the feed-forward, and real PX4 held 2 m/s for 20 s,
    # 50 m past its target. Cruise at 2 m/s long enough for the slow mode to fill, then brake.
    pred = ResponsePredictor(replace(load_profile("px4_sih").params, ff_gain=1.1365), adapt=False)
    cruise = np.array([[2.0, 0.0, 0.0]])
    for k in range(400):
        pred.commanded(k * 0.05, cruise)
    pred.predict(np.zeros((1, 3)), cruise, np.array([20.0]), 0.05)
    u = np.array([[-1.9, 0.5]])
    v_pred = np.array([[2.0, 0.0]])
    v_sp = pred.compensate(v_pred, u, 0.05)
    assert v_sp[0, 0] <= v_pred[0, 0] + 1e-9, v_sp
