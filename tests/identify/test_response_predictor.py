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
from dgf_mav.identify.model import ResponseParams
from dgf_mav.identify.profile import load_profile
from dgf_mav.identify.script import standard_script
from mock_autopilot.response import Response, load_response

from tests.identify.drive import hovering

pytestmark = pytest.mark.cpu_bound  # steps the physics directly: no socket, no clock

RATE = 200.0
# A two-mode vehicle (PX4 SIH as first fitted with that model): gain adaptation, the slow-mode
# inverse and the braking rule belong to the two-mode model.
TWO_MODE = dict(delay=0.0491, shaping_tau=0.0511, fast_tau=0.2941, fast_gain=0.6498, slow_tau=6.7776,
                slow_gain=0.3486, ff_gain=0.7738, accel_max=5.0, z_tau=0.1249, z_gain=0.9904)
TWO_MODE_PARAMS = ResponseParams(**TWO_MODE)
TWO_MODE_MOCK = Response(name="two_mode", **TWO_MODE)


def _aim(pred) -> float:
    """How far past the target instant the response predictor aims (when a setpoint sent now
    has acted: the dead time, and for a loop vehicle its thrust lag too)."""
    if not isinstance(pred, ResponsePredictor) or not pred.n:
        return 0.0
    return float(pred.p["delay"][0] + pred.p["thrust_tau"][0])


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
                # Ask the response predictor for the same instant it aims at.
                qp, _ = pred.predict(q, v, np.array([t]), t + horizon - _aim(pred))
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


@pytest.mark.parametrize("profile", ["px4_sih", "two_mode"])
def test_profile_predictor_beats_the_old_lag_model_on_px4(profile: str) -> None:
    params, mock = ((load_profile("px4_sih").params, load_response("px4_sih")) if profile == "px4_sih"
                    else (TWO_MODE_PARAMS, TWO_MODE_MOCK))
    new, old = _fly(mock, [ResponsePredictor(params, adapt=False), VelocityLagPredictor(tau=0.2, a_max=5.0)])
    assert new < 0.5 * old, (new, old)


def test_gain_adapts_to_a_vehicle_that_falls_short_and_stays_bounded() -> None:
    short = replace(TWO_MODE_MOCK, name="short", fast_gain=TWO_MODE["fast_gain"] * 0.8,
                    slow_gain=TWO_MODE["slow_gain"] * 0.8)
    pred = ResponsePredictor(TWO_MODE_PARAMS)
    _fly(short, [pred], duration=120.0)
    assert abs(float(pred.gain[0]) - 0.8) <= 0.08, pred.gain


def test_garbage_velocities_cannot_push_the_gain_out_of_bounds() -> None:
    pred = ResponsePredictor(TWO_MODE_PARAMS)
    _fly(TWO_MODE_MOCK, [pred], corrupt=True, duration=120.0)
    assert GAIN_MIN <= float(pred.gain[0]) <= GAIN_MAX
    assert abs(float(pred.gain[0]) - 1.0) <= 0.15, pred.gain


def test_garbage_velocities_cannot_wind_up_a_loop_vehicles_integrator() -> None:
    params = load_profile("px4_sih").params
    clean, corrupt = ResponsePredictor(params), ResponsePredictor(params)
    _fly(load_response("px4_sih"), [clean], duration=120.0)
    _fly(load_response("px4_sih"), [corrupt], corrupt=True, duration=120.0)
    assert np.hypot(*corrupt.integ[0]) <= params.accel_max + 1e-9
    # A fifth of the samples 8 m/s off: the integrator still says what the clean one says.
    assert np.hypot(*(corrupt.integ[0] - clean.integ[0])) < 0.3, (corrupt.integ, clean.integ)


def test_compensation_asks_px4_for_more_than_the_plain_law_early_in_a_step() -> None:
    pred = ResponsePredictor(TWO_MODE_PARAMS, adapt=False)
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
    pred = ResponsePredictor(replace(TWO_MODE_PARAMS, ff_gain=1.1365), adapt=False)
    cruise = np.array([[2.0, 0.0, 0.0]])
    for k in range(400):
        pred.commanded(k * 0.05, cruise)
    pred.predict(np.zeros((1, 3)), cruise, np.array([20.0]), 0.05)
    u = np.array([[-1.9, 0.5]])
    v_pred = np.array([[2.0, 0.0]])
    v_sp = pred.compensate(v_pred, u, 0.05)
    assert v_sp[0, 0] <= v_pred[0, 0] + 1e-9, v_sp


def _cruise(vehicle: Response, params: ResponseParams, *, speed: float = 1.5, seconds: float = 10.0) -> float:
    """Fly one vehicle the way ``fly`` does (predict, ask an acceleration that brings it to
    ``speed``, send the model's inverse with that acceleration as feed-forward); its speed at
    the end."""
    ph = hovering(vehicle, RATE)
    pred = ResponsePredictor(params)
    dt = 1.0 / RATE
    for k in range(int(seconds * RATE)):
        t = k * dt
        if k % 10 == 0:
            q, v = ph.pos.copy(), ph.vel.copy()
            qp, vp = pred.predict(q, v, np.array([t]), t)
            u = np.array([[min(1.0 * (speed - vp[0, 0]), 2.0), -vp[0, 1]]])
            v_sp = pred.compensate(vp[:, :2], u, 0.05)
            sp = np.array([[v_sp[0, 0], v_sp[0, 1], 0.0]])
            ff = np.array([[u[0, 0], u[0, 1], 0.0]])
            ph.vel_sp[0], ph.acc_sp[0] = sp[0], ff[0]
            pred.commanded(t, sp, ff)
        ph.step(dt)
    return float(ph.vel[0, 0])


def test_a_loop_vehicle_gets_the_acceleration_asked_despite_its_drag() -> None:
    """PX4 on SIH drags 0.9 m/s² per m/s; the feed-forward alone never pays it (the setpoint
    tracks the speed, so PX4's integrator does not charge). The loop inverse leads the setpoint
    by the drag, so the vehicle reaches the speed it is steered to."""
    params = load_profile("px4_sih").params
    assert _cruise(load_response("px4_sih"), params) >= 1.4


def test_the_observed_integrator_pays_for_drag_the_profile_does_not_know() -> None:
    """A vehicle with 50 % more drag than its profile (a heavier airframe, a real PX4 whose
    integrator held less than the model's): the velocity the model misses corrects the
    integrator, so it still gets there."""
    params = load_profile("px4_sih").params
    draggy = replace(load_response("px4_sih"), name="draggy", drag=1.5 * params.drag, ff_gain=0.85)
    assert _cruise(draggy, params, seconds=14.0) >= 1.4
