"""Walls with holes: β projections on rotated walls and at hole edges, crossings, membership."""
import math

import numpy as np
import pytest

from dgf_mav.core.flocking import FlockingParams
from dgf_mav.core.obstacles import Scene

P = FlockingParams()


def rotated_scene(angle_deg: float) -> tuple[Scene, np.ndarray, np.ndarray]:
    a = math.radians(angle_deg)
    t = np.array([math.cos(a), math.sin(a)])
    start, end = -50 * t, 50 * t
    scene = Scene.build([(tuple(start), tuple(end), [("H", (0.0, 0.0), 4.0)])], {"H": tuple(np.array([-t[1], t[0]]) * 20)})
    return scene, t, np.array([-t[1], t[0]])


@pytest.mark.parametrize("angle", [0.0, 30.0, 90.0, 137.0])
def test_beta_repulsion_is_along_the_normal_on_rotated_walls(angle):
    scene, t, n = rotated_scene(angle)
    q = np.array([10 * t - 1.0 * n])  # 1 m in front of a solid part, 10 m from the hole
    u = scene.beta_terms(q, np.zeros_like(q), P)
    assert np.dot(u[0], n) < 0  # pushed away from the wall (back toward -n)
    assert abs(np.dot(u[0], t)) < 1e-9  # no tangential push on a solid interior


def test_hole_edge_is_a_point_obstacle_with_zero_velocity():
    scene, t, n = rotated_scene(0.0)
    # Inside the 4 m opening (edges at ±2 along the wall), 0.8 m from one edge, at rest:
    # pushed straight away from the edge point, along the wall.
    q = np.array([1.2 * t])
    u = scene.beta_terms(q, np.zeros_like(q), P)
    assert np.dot(u[0], t) < 0 and abs(np.dot(u[0], n)) < 1e-9
    # Same place, moving along the wall: an edge β agent does not move, so the damping term
    # opposes the whole velocity (an interior β agent would share the tangential part).
    p = np.array([0.5 * t])
    u_moving = scene.beta_terms(q, p, P)
    assert np.dot(u_moving[0], t) < np.dot(u[0], t)
    # In the middle of the hole nothing is within d' = 1.5 m: no force at all.
    assert np.allclose(scene.beta_terms(np.array([[0.0, 0.0]]), p, P), 0.0)


def test_interior_beta_velocity_is_the_tangential_part():
    scene, t, n = rotated_scene(0.0)
    q = np.array([[20.0, -1.0]])
    p_tangential = np.array([[1.0, 0.0]])
    u = scene.beta_terms(q, p_tangential, P)
    assert abs(u[0, 0]) < 1e-9  # β agent moves with the UAV along the wall: no damping along it


def test_wall_pieces_leave_the_openings_out():
    scene = Scene.build([((0, -10), (0, 10), [("A", (0, -4), 2.0), ("B", (0, 5), 4.0)])],
                        {"A": (10, -4), "B": (10, 5)})
    assert scene.seg_len.tolist() == pytest.approx([5.0, 6.0, 3.0])
    assert scene.walls[0].normal.tolist() == pytest.approx([1.0, 0.0])  # toward the targets


def test_in_hole_and_opening_lookup():
    scene = Scene.build([((0, -10), (0, 10), [("A", (0, -4), 2.0), ("B", (0, 5), 4.0)])],
                        {"A": (10, -4), "B": (10, 5)})
    q = np.array([[0.5, -4.0], [0.5, 6.5], [2.0, 5.0], [0.0, 0.0]])
    assert scene.in_hole(q).tolist() == [0, 1, -1, -1]
    assert scene.signed_distance(np.array([[-3.0, 0.0]]))[0, 0] == pytest.approx(-3.0)


def test_wall_barrier_keeps_a_pushed_uav_off_the_wall_but_lets_it_through_the_hole():
    scene = Scene.build([((0, -50), (0, 50), [("H", (0, 0), 3.6)])], {"H": (20, 0)})
    dt = 0.05
    # A UAV 3 m before a solid part, flying at it at 3 m/s while something pushes it on at
    # 20 m/s² (a crowd behind it): with the barrier it never closes within keep_out.
    for start_east, expect_through in ((10.0, False), (0.0, True)):
        q = np.array([[-3.0, start_east]])
        p = np.array([[3.0, 0.0]])
        closest = np.inf
        for _ in range(200):
            u = np.array([[20.0, 0.0]]) + scene.beta_terms(q, p, P)
            u, _changed = scene.wall_barrier(q, p, u, dt, keep_out=1.4, zone=P.r_obstacle)
            q = q + p * dt + 0.5 * u * dt * dt
            p = p + u * dt
            if not expect_through:
                closest = min(closest, abs(q[0, 0]))
        if expect_through:
            assert q[0, 0] > 5.0  # straight through the middle of the 3.6 m hole
        else:
            assert q[0, 0] < 0 and closest > 1.3


def test_wall_barrier_leaves_motion_along_and_away_from_the_wall_alone():
    scene = Scene.build([((0, -50), (0, 50), [("H", (0, 0), 3.6)])], {"H": (20, 0)})
    q = np.array([[-1.6, 20.0], [-1.0, -20.0]])
    p = np.array([[0.0, 2.0], [-1.0, 0.0]])  # along the wall; moving away from it
    u = np.array([[0.0, 1.0], [-2.0, 0.0]])
    out, changed = scene.wall_barrier(q, p, u, 0.05, keep_out=1.4, zone=P.r_obstacle)
    np.testing.assert_allclose(out, u)
    assert not changed.any()
