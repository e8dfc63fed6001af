"""The safety envelope's geometry and hold/release logic, on plain arrays."""
from __future__ import annotations

import numpy as np

from dgf_mav.flight.safety import (EnvelopeConfig, SafetyEnvelope, box_fence, closest_approach, conflict_pairs,
                                   fence_clamp, inside_polygon, mission_fence)
from dgf_mav.mission import load_mission

from .scenarios import MISSION

SQUARE = box_fence(np.array([[0.0, 0.0], [100.0, 100.0]]), 0.0)


def _env(**kw) -> SafetyEnvelope:
    cfg = dict(fence=SQUARE, width=2.0, min_altitude=2.0, max_altitude=50.0, max_speed=5.0, max_accel=8.0)
    cfg.update(kw)
    return SafetyEnvelope(EnvelopeConfig(**cfg), 3)


def test_inside_polygon_any_winding() -> None:
    q = np.array([[50.0, 50.0], [-1.0, 50.0], [50.0, 101.0]])
    assert inside_polygon(q, SQUARE).tolist() == [True, False, False]
    assert inside_polygon(q, SQUARE[::-1]).tolist() == [True, False, False]


def test_outward_velocity_is_removed_near_the_fence_tangential_kept() -> None:
    q = np.array([[99.0, 50.0], [50.0, 50.0]])
    v = np.array([[3.0, 2.0], [3.0, 2.0]])
    for poly in (SQUARE, SQUARE[::-1]):
        out, inside = fence_clamp(q, v, poly, buffer=5.0)
        np.testing.assert_allclose(out[0], [0.0, 2.0])  # north (outward) removed, east kept
        np.testing.assert_allclose(out[1], [3.0, 2.0])  # far from the fence: untouched
        assert inside.all()
    inward, _ = fence_clamp(q, np.array([[-3.0, 0.0], [0, 0]]), SQUARE, 5.0)
    np.testing.assert_allclose(inward[0], [-3.0, 0.0])  # moving back in is always allowed


def test_vehicle_outside_is_held_and_reported_once() -> None:
    env = _env()
    q = np.array([[120.0, 50.0], [50.0, 50.0], [20.0, 20.0]])
    v = np.full((3, 3), 1.0)
    active = np.ones(3, dtype=bool)
    r = env.apply(q, np.full(3, 10.0), v, np.ones((3, 3)), active, dgf=True)
    np.testing.assert_allclose(r.v_sp[0, :2], 0.0)
    assert [e["kind"] for e in r.events] == ["geofence_breach"]
    r = env.apply(q, np.full(3, 10.0), v, np.ones((3, 3)), active, dgf=True)
    assert r.events == []  # reported on change, not every cycle


def test_altitude_limits_stop_climb_above_max_and_descent_below_min_in_dgf() -> None:
    env = _env()
    q = np.array([[10.0, 10.0], [50.0, 50.0], [80.0, 80.0]])
    v = np.array([[0, 0, -1.0], [0, 0, 1.0], [0, 0, -1.0]])  # NED: up, down, up
    alt = np.array([50.5, 1.0, 10.0])
    r = env.apply(q, alt, v, np.zeros((3, 3)), np.ones(3, dtype=bool), dgf=True)
    assert r.v_sp[:, 2].tolist() == [0.0, 0.0, -1.0]
    assert sorted(e["limit"] for e in r.events) == ["max", "min"]
    climb = _env().apply(q, alt, v, np.zeros((3, 3)), np.ones(3, dtype=bool), dgf=False)
    assert climb.v_sp[1, 2] == 1.0  # climb-out phase: below min altitude is where we start


def test_closest_approach_and_conflicts_only_for_closing_pairs() -> None:
    q = np.array([[0.0, 0.0], [4.0, 0.0], [50.0, 0.0], [51.5, 0.0]])
    v = np.array([[3.0, 0.0], [-3.0, 0.0], [-1.0, 0.0], [1.0, 0.0]])
    d = closest_approach(q, v, np.array([[0, 1], [2, 3]]), 0.5)
    np.testing.assert_allclose(d, [1.0, 1.5])  # 2 and 3 separate: closest now
    pairs, dmin = conflict_pairs(q, v, width=2.0, horizon=0.5)
    assert pairs.tolist() == [[0, 1]] and dmin[0] < 2.0
    # 2 and 3 are 1.5 m apart but separating: holding them would keep them close
    pairs, _ = conflict_pairs(q, v * 0 + np.array([[0, 0], [0, 0], [-1, 0], [1, 0]]), width=2.0, horizon=0.5)
    assert pairs.tolist() == []


def test_predicted_loss_of_separation_holds_the_pair_until_it_clears() -> None:
    env = _env()
    q = np.array([[10.0, 10.0], [10.0, 14.0], [60.0, 60.0]])
    v = np.array([[0, 3.0, 0], [0, -3.0, 0], [2.0, 0, 0]])
    active = np.ones(3, dtype=bool)
    r = env.apply(q, np.full(3, 10.0), v, np.ones((3, 3)), active, dgf=True)
    np.testing.assert_allclose(r.v_sp[:2, :2], 0.0)
    np.testing.assert_allclose(r.a_ff[:2, :2], 0.0)
    np.testing.assert_allclose(r.v_sp[2], v[2])  # the bystander flies on
    assert [e["kind"] for e in r.events] == ["separation_hold"] and r.events[0]["uavs"] == [0, 1]
    # the core now pushes them apart: released, reported
    apart = np.array([[0, -1.0, 0], [0, 1.0, 0], [2.0, 0, 0]])
    r = env.apply(q, np.full(3, 10.0), apart, np.zeros((3, 3)), active, dgf=True)
    assert [e["kind"] for e in r.events] == ["separation_clear"] and not env.held.any()
    np.testing.assert_allclose(r.v_sp, apart)


def test_lattice_spacing_never_triggers_a_hold() -> None:
    rng = np.random.default_rng(0)
    g = np.stack(np.meshgrid(np.arange(6) * 4.4, np.arange(6) * 4.4), axis=-1).reshape(-1, 2)
    env = SafetyEnvelope(EnvelopeConfig(fence=box_fence(g, 50.0), width=2.0, min_altitude=2.0, max_altitude=50.0,
                                        max_speed=5.0, max_accel=8.0), len(g))
    for _ in range(50):
        v = np.zeros((len(g), 3))
        v[:, :2] = np.array([4.0, 0.0]) + rng.normal(0, 0.5, (len(g), 2))
        r = env.apply(g, np.full(len(g), 10.0), v, np.zeros_like(v), np.ones(len(g), dtype=bool), dgf=True)
        assert r.events == []


def test_default_fence_boxes_walls_spawn_targets_and_start_positions() -> None:
    m = load_mission(MISSION)
    fence = mission_fence(m, extra_points=np.array([[-80.0, 0.0]]))
    assert inside_polygon(np.array([[0.0, 0.0], [70.0, 15.0], [50.0, 100.0], [-80.0, 0.0]]), fence).all()
    assert not inside_polygon(np.array([[0.0, 200.0]]), fence).any()
    poly = m.with_overrides(**{"safety.geofence": [[0, 0], [10, 0], [10, 10]]})
    np.testing.assert_allclose(mission_fence(poly), [[0, 0], [10, 0], [10, 10]])
