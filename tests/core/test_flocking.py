"""Olfati-Saber primitives against hand-computed values and their defining properties."""
import math

import numpy as np
import pytest

from dgf_mav.core.flocking import (
    FlockingParams,
    accumulate,
    alpha_pair_terms,
    bump,
    neighbour_pairs,
    phi,
    phi_alpha,
    phi_beta,
    sigma1,
    sigma_grad,
    sigma_norm,
    u_gamma,
)

P = FlockingParams()


def test_sigma_norm_hand_values():
    # ‖(3,4)‖ = 5, ε = 0.1: (√(1 + 2.5) − 1)/0.1 = 8.7082869...
    assert sigma_norm(np.array([3.0, 4.0]), 0.1) == pytest.approx((math.sqrt(3.5) - 1) / 0.1)
    assert sigma_norm(np.zeros(2), 0.1) == 0.0


def test_sigma_norm_gradient_matches_finite_differences():
    rng = np.random.default_rng(1)
    for z in rng.normal(scale=4.0, size=(20, 2)):
        h = 1e-6
        numeric = np.array([
            (sigma_norm(z + h * e, 0.1) - sigma_norm(z - h * e, 0.1)) / (2 * h) for e in np.eye(2)
        ])
        np.testing.assert_allclose(sigma_grad(z, 0.1), numeric, rtol=1e-5, atol=1e-8)


def test_sigma1_is_bounded_and_odd():
    z = np.linspace(-100, 100, 101)
    assert np.all(np.abs(sigma1(z)) < 1)
    np.testing.assert_allclose(sigma1(-z), -sigma1(z))


def test_bump_values_and_continuity():
    h = 0.2
    assert bump(np.array([0.0, 0.1, 0.19999]), h).tolist() == [1.0, 1.0, 1.0]
    assert bump(np.array([1.0, 1.5, -0.1]), h).tolist() == [0.0, 0.0, 0.0]
    assert bump(np.array([0.6]), h)[0] == pytest.approx(0.5)  # midpoint of the cosine ramp
    # Continuous at both joints (h and 1).
    eps = 1e-7
    for x in (h, 1.0):
        assert bump(np.array([x - eps]), h)[0] == pytest.approx(bump(np.array([x + eps]), h)[0], abs=1e-5)
    # Monotone non-increasing on [0, 1].
    xs = np.linspace(0, 1, 1001)
    assert np.all(np.diff(bump(xs, h)) <= 1e-12)


def test_phi_zero_at_zero_when_a_equals_b_and_for_uneven_sigmoid():
    assert phi(np.array([0.0]), 5.0, 5.0)[0] == pytest.approx(0.0)
    assert phi(np.array([0.0]), 2.0, 7.0)[0] == pytest.approx(0.0, abs=1e-12)


def test_phi_alpha_sign_and_range():
    # Repulsive below d (negative), zero at d, attractive between d and r, zero beyond r.
    d_alpha, r_alpha = P.d_alpha, P.r_alpha
    assert phi_alpha(np.array([d_alpha]), P)[0] == pytest.approx(0.0, abs=1e-12)
    assert phi_alpha(np.array([0.5 * d_alpha]), P)[0] < 0
    assert phi_alpha(np.array([0.5 * (d_alpha + r_alpha)]), P)[0] > 0
    assert phi_alpha(np.array([r_alpha * 1.01]), P)[0] == 0.0


def test_phi_beta_repulsive_inside_d_prime_only():
    d_beta = P.d_beta
    inside = phi_beta(np.linspace(0.01, 0.95 * d_beta, 20), P)
    assert np.all(inside < 0)
    assert phi_beta(np.array([d_beta * 1.001, 10.0]), P).tolist() == [0.0, 0.0]


def test_alpha_pair_is_repulsive_when_too_close_and_attractive_when_far():
    q = np.array([[0.0, 0.0], [3.0, 0.0], [20.0, 0.0], [25.5, 0.0]])
    p = np.zeros_like(q)
    i, j = neighbour_pairs(q, P.r)
    grad, rep, _cons = alpha_pair_terms(q, p, i, j, P)
    pairs = dict(zip(zip(i.tolist(), j.tolist()), grad))
    assert pairs[(0, 1)][0] < 0  # 3 m < d: pushed away from j (which is at +x)
    assert pairs[(2, 3)][0] > 0  # 5.5 m > d: pulled toward j
    np.testing.assert_allclose(rep[np.array(list(pairs)) .tolist().index([2, 3])], 0.0)
    assert (0, 2) not in pairs  # beyond r


def test_kdtree_and_dense_neighbour_search_agree():
    rng = np.random.default_rng(3)
    q = rng.uniform(-40, 40, size=(400, 2))
    i, j = neighbour_pairs(q, 6.0)
    got = set(zip(i.tolist(), j.tolist()))
    d = np.linalg.norm(q[:, None] - q[None], axis=2)
    want = {(a, b) for a in range(400) for b in range(a + 1, 400) if d[a, b] < 6.0}
    assert got == want
    dense = neighbour_pairs(q[:50], 6.0)
    assert set(zip(*(x.tolist() for x in dense))) == {(a, b) for a, b in want if b < 50}


def test_accumulate_sums_by_index():
    out = accumulate(3, np.array([0, 2, 0]), np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]]))
    np.testing.assert_allclose(out, [[6, 8], [0, 0], [3, 4]])


def test_u_gamma_cruise_speed_is_cq_over_cp():
    # Far from the target, σ1 saturates at 1: u = 0 when |p| = cqγ/cpγ = 1.8 m/s (Fig. 6).
    q = np.array([[-1000.0, 0.0]])
    p = np.array([[1.8, 0.0]])
    assert np.abs(u_gamma(q, p, np.zeros(2), P)).max() < 1e-3
