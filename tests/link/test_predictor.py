import numpy as np
import pytest

from dgf_mav.flight.predictor import (ConstantVelocityPredictor, NoPredictor, ResponsePredictor, VelocityLagPredictor,
                                      make_predictor)


def test_constant_velocity_extrapolates_by_each_vehicles_age() -> None:
    pred = ConstantVelocityPredictor()
    q = np.array([[0.0, 0.0], [10.0, 0.0]])
    v = np.array([[1.0, 2.0], [0.0, -1.0]])
    q2, v2 = pred.predict(q, v, np.array([0.9, 0.95]), 1.0)
    np.testing.assert_allclose(q2, [[0.1, 0.2], [10.0, -0.05]])
    np.testing.assert_allclose(v2, v)


def test_never_heard_vehicle_is_not_extrapolated() -> None:
    q2, _ = ConstantVelocityPredictor().predict(np.zeros((1, 2)), np.ones((1, 2)), np.array([-np.inf]), 5.0)
    np.testing.assert_allclose(q2, [[0.0, 0.0]])


def _truth(tau: float, v0: float, v_cmd: float, t: float) -> tuple[float, float]:
    """First-order lag from v0 toward v_cmd (no accel limit): exact position and velocity."""
    e = np.exp(-t / tau)
    return v_cmd * t + (v0 - v_cmd) * tau * (1 - e), v_cmd + (v0 - v_cmd) * e


def test_model_predictor_follows_a_known_first_order_trajectory() -> None:
    tau = 0.2
    pred = VelocityLagPredictor(tau=tau, a_max=None, step=0.002)
    # The vehicle flew at 0 m/s; at t = 1.00 a setpoint of 2 m/s took effect.
    pred.commanded(0.95, np.array([[0.0, 0.0]]))
    pred.commanded(1.00, np.array([[2.0, 0.0]]))
    # Sample taken at t = 1.00 (at rest, x = 0); predict to t = 1.10.
    q, v = pred.predict(np.zeros((1, 2)), np.zeros((1, 2)), np.array([1.0]), 1.10)
    x, vx = _truth(tau, 0.0, 2.0, 0.10)
    assert q[0, 0] == pytest.approx(x, rel=1e-3)
    assert v[0, 0] == pytest.approx(vx, rel=1e-3)
    # Constant velocity would have said "still at rest": the model is what sees the change.
    q_cv, _ = ConstantVelocityPredictor().predict(np.zeros((1, 2)), np.zeros((1, 2)), np.array([1.0]), 1.10)
    assert q_cv[0, 0] == 0.0 < q[0, 0]


def test_model_predictor_switches_setpoints_inside_the_horizon_and_respects_accel_limit() -> None:
    pred = VelocityLagPredictor(tau=0.2, a_max=1.0, step=0.001)
    pred.commanded(0.0, np.array([[5.0, 0.0, 0.0]]))
    q, v = pred.predict(np.zeros((1, 3)), np.zeros((1, 3)), np.array([0.0]), 0.2)
    # 1 m/s² limit binds (the lag alone would demand 25 m/s²): v = a·t, x = a·t²/2.
    assert v[0, 0] == pytest.approx(0.2, rel=1e-2)
    assert q[0, 0] == pytest.approx(0.02, rel=2e-2)


def test_factory_and_identity() -> None:
    assert isinstance(make_predictor("model"), ResponsePredictor)
    assert isinstance(make_predictor("lag"), VelocityLagPredictor)
    assert isinstance(make_predictor("cv"), ConstantVelocityPredictor)
    q, _ = NoPredictor().predict(np.ones((2, 2)), np.ones((2, 2)), np.zeros(2), 1.0)
    np.testing.assert_allclose(q, 1.0)
    with pytest.raises(ValueError):
        make_predictor("magic")


def test_model_predictor_adds_the_acceleration_feed_forward() -> None:
    pred = VelocityLagPredictor(tau=0.2, a_max=None, step=0.001)
    # v_sp equal to the current velocity: only the feed-forward moves it (a = a_ff).
    pred.commanded(0.0, np.array([[1.0, 0.0]]), np.array([[2.0, 0.0]]))
    q, v = pred.predict(np.zeros((1, 2)), np.array([[1.0, 0.0]]), np.array([0.0]), 0.05)
    # v' = (1 - v)/τ + 2 → v(t) = 1 + 2τ(1 - e^{-t/τ})
    expected_v = 1.0 + 2 * 0.2 * (1 - np.exp(-0.05 / 0.2))
    assert v[0, 0] == pytest.approx(expected_v, rel=1e-3)
    assert q[0, 0] > 0.05  # faster than the 1 m/s it started with
