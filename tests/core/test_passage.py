"""Pipelined passage pieces: the grant prediction, the hole gate, lanes, re-balancing, events."""
from itertools import pairwise
from pathlib import Path

import numpy as np
import pytest

from dgf_mav.core import Controller, FlockingParams, GameParams, MotionState, Scene
from dgf_mav.core.obstacles import IN_HOLE_DEPTH
from dgf_mav.core.passage import predicted_clearance
from dgf_mav.core.vectors import clamp_norm
from dgf_mav.mission import load_mission
from dgf_mav.mission.scenario import initial_positions, make_controller

ROOT = Path(__file__).resolve().parents[2]
PARAMS = FlockingParams()
NORMAL = np.array([1.0, 0.0])


def one_hole_scene(width: float = 3.6) -> Scene:
    return Scene.build([((50.0, -100.0), (50.0, 100.0), [("A", (50.0, 0.0), width)])], {"A": (70.0, 0.0)})


def controller(scene: Scene, n: int, **game) -> Controller:
    return Controller(scene, n, game=GameParams(**game), dt=0.05, wall_keep_out=1.4)


def test_prediction_keeps_a_follower_starting_from_rest_behind_a_cruising_leader():
    x = np.array([[38.0, 0.0], [44.0, 0.0]])  # candidate 6 m behind the leader
    v = np.array([[0.0, 0.0], [1.8, 0.0]])
    aim = np.array([[200.0, 0.0], [200.0, 0.0]])
    gap, both = predicted_clearance(x, v, aim, np.ones(2), x[:, 0] - 50.0, NORMAL, PARAMS, horizon=6.0)
    assert gap == pytest.approx(6.0)  # never closer than now: the leader is faster all along
    assert not both


def test_prediction_sees_a_faster_follower_closing_in_and_sharing_the_hole():
    x = np.array([[46.0, 0.0], [49.5, 0.0]])
    v = np.array([[3.0, 0.0], [0.0, 0.0]])  # follower fast, leader stopped in the hole
    aim = np.array([[200.0, 0.0], [49.5, 0.0]])
    gap, both = predicted_clearance(x, v, aim, np.array([1.0, 0.0]), x[:, 0] - 50.0, NORMAL, PARAMS,
                                    horizon=6.0)
    assert gap < 1.0
    assert both


def test_gate_stops_a_second_uav_in_front_of_an_occupied_hole():
    scene = one_hole_scene(width=8.0)  # wide enough that the pair spacing alone would allow two
    ctrl = controller(scene, 2)
    q = np.array([[50.0, 0.0], [45.0, 1.0]])  # 0 sits in the hole, 1 rushes at it
    p = np.array([[0.0, 0.0], [1.8, 0.0]])
    for _ in range(120):
        u = np.array([[0.0, 0.0], [1.0, 0.0]])  # 1 pushed toward the plane with full pull
        u, _ = ctrl.pipeline.gate(q, p, u, scene.signed_distance(q), 0.05, ctrl.stage)
        u = clamp_norm(u, 8.0)
        q[1] += p[1] * 0.05 + 0.5 * u[1] * 0.05**2
        p[1] += u[1] * 0.05
        assert scene.signed_distance(q)[1, 0] < -IN_HOLE_DEPTH
    assert scene.in_hole(q).tolist() == [0, -1]


def test_gate_lets_the_next_one_in_once_the_hole_is_free():
    scene = one_hole_scene()
    ctrl = controller(scene, 2)
    q = np.array([[53.0, 0.0], [47.0, 0.0]])  # 0 already through the slab
    p = np.array([[1.8, 0.0], [1.8, 0.0]])
    u = np.array([[0.5, 0.0], [0.5, 0.0]])
    gated, slowed = ctrl.pipeline.gate(q, p, u, scene.signed_distance(q), 0.05, ctrl.stage)
    assert slowed == 0 and np.array_equal(gated, u)


def test_lane_orders_by_distance_and_never_pulls_a_uav_back():
    scene = one_hole_scene()
    ctrl = controller(scene, 4)
    q = np.array([[20.0, 3.0], [44.0, 1.0], [38.0, -2.0], [-30.0, 0.0]])
    s = scene.signed_distance(q)[:, 0]
    order, slots, vel = ctrl.pipeline.lane(0, q, s, np.arange(4))
    assert order.tolist() == [1, 2, 0, 3]
    assert np.allclose(slots[:, 1], 0.0)  # all on the hole's axis
    assert slots[:, 0].tolist() == pytest.approx([45.0, 40.0, 35.0, 30.0])  # entry d out, d apart
    assert np.all(slots[:, 0] >= q[order, 0])  # nobody is pulled away from the hole
    assert np.allclose(vel, 0.0)


def test_lane_slot_behind_the_head_makes_room_for_it():
    scene = one_hole_scene()
    ctrl = controller(scene, 2)
    q = np.array([[44.0, 3.0], [42.0, 0.0]])  # head off the axis, the next one on it, abreast
    s = scene.signed_distance(q)[:, 0]
    order, slots, _ = ctrl.pipeline.lane(0, q, s, np.arange(2))
    assert order.tolist() == [0, 1]
    # The second one would hold its place (it is ahead of its slot) and block the head's way
    # onto the axis; its slot stays a spacing behind the head's instead.
    assert slots[:, 0].tolist() == pytest.approx([45.0, 40.0])


def test_a_uav_on_the_axis_leads_one_barely_nearer_but_off_to_the_side():
    """Only a head in front of the opening is granted: a head 3.5 m off the axis, with the next
    UAV on the axis a metre behind it, held the hole idle for 8 s (sim, seed 4)."""
    scene = one_hole_scene()
    ctrl = controller(scene, 2)
    q = np.array([[43.0, 3.5], [42.0, 0.0]])  # 7.8 m from the hole's centre, and 8.0 m
    s = scene.signed_distance(q)[:, 0]
    order, _, _ = ctrl.pipeline.lane(0, q, s, np.arange(2))
    assert order.tolist() == [1, 0]
    assert ctrl.pipeline.aligned(0, q[1]) and not ctrl.pipeline.aligned(0, q[0])


def test_a_head_at_the_edge_of_the_opening_is_granted_far_out_not_at_the_wall():
    """Granted at the edge 2.3 m before the wall, a head was stopped by the gate, slid along
    the wall and met the passer behind it at 3.89 m (sim N=100): near the wall it must be
    nearer the axis, since onto_axis needs about 2 s to bring it in from the edge."""
    pipe = controller(one_hole_scene(), 1).pipeline
    assert pipe.aligned(0, np.array([40.0, 1.7]))  # 10 m out: within the half-width will do
    assert not pipe.aligned(0, np.array([47.7, 1.7]))  # 2.3 m out at the edge: not yet
    assert pipe.aligned(0, np.array([47.7, 0.5]))
    assert not pipe.aligned(0, np.array([49.5, 0.7]))  # at the wall only the middle of the opening


def test_a_member_nearer_the_wall_than_the_last_passer_waits_beside_the_axis():
    """One that came in from the side after the last grant stood on the axis in front of the
    passer, at the wall where neither could give way (sim N=100: 3.96 m)."""
    scene = one_hole_scene()
    ctrl = controller(scene, 3)
    q = np.array([[46.0, 2.5], [47.0, -1.0], [20.0, 0.5]])
    s = scene.signed_distance(q)[:, 0]
    order, slots, _ = ctrl.pipeline.lane(0, q, s, np.arange(3), leader=(15.0, 1.8))  # passer 15 m out
    lateral = dict(zip(order.tolist(), slots[:, 1].tolist()))
    assert lateral[0] == pytest.approx(PARAMS.d) and lateral[1] == pytest.approx(-PARAMS.d)  # each on its side
    assert lateral[2] == 0.0  # behind the passer: on the axis, as before
    _, plain, _ = ctrl.pipeline.lane(0, q, s, np.arange(3))  # nobody passing: all on the axis
    assert np.allclose(plain[:, 1], 0.0)


def test_lane_trails_a_moving_leader():
    scene = one_hole_scene()
    ctrl = controller(scene, 2)
    q = np.array([[22.0, 0.0], [10.0, 0.0]])
    s = scene.signed_distance(q)[:, 0]
    _, slots, vel = ctrl.pipeline.lane(0, q, s, np.arange(2), leader=(25.0, 1.5))  # leader 25 m out
    # Slots trail the leader by 1 and 2 spacings (30 and 35 m out) and move with it, but 0 is
    # already ahead of its slot: it keeps its place (28 m out) and waits.
    assert slots[:, 0].tolist() == pytest.approx([22.0, 15.0])
    assert vel[:, 0].tolist() == pytest.approx([0.0, 1.5])


def test_rebalance_moves_the_cheapest_tail_uav_only_when_it_pays():
    scene = Scene.build([((50.0, -100.0), (50.0, 100.0), [("A", (50.0, -10.0), 3.6), ("B", (50.0, 10.0), 3.6)])],
                        {"A": (70.0, -10.0), "B": (70.0, 10.0)})
    ctrl = controller(scene, 7)
    q = np.array([[40.0, -10.0], [35.0, -10.0], [30.0, -10.0], [25.0, -8.0], [20.0, -2.0], [15.0, -12.0],
                  [40.0, 10.0]])
    movable = np.ones(7, dtype=bool)
    queues = {0: np.arange(6), 1: np.array([6])}
    move = ctrl.pipeline.rebalance((0, 1), queues, {0: 6, 1: 1}, q, movable)
    assert move == (4, 1)  # in the tail and nearest the other lane
    movable[4] = False
    assert ctrl.pipeline.rebalance((0, 1), queues, {0: 6, 1: 1}, q, movable) == (3, 1)
    assert ctrl.pipeline.rebalance((0, 1), queues, {0: 3, 1: 1}, q, movable) is None  # within margin


def test_unknown_mode_is_refused():
    with pytest.raises(ValueError, match="mode"):
        controller(one_hole_scene(), 2, mode="fastest")


def run_events(mode: str, seed: int = 0) -> tuple[list[dict], list[np.ndarray]]:
    mission = load_mission(ROOT / "missions" / "two_holes.yaml").with_overrides(
        **{"game.mode": mode, "swarm.spawn.seed": seed})
    ctrl = make_controller(mission)
    q = initial_positions(mission)
    p = np.zeros_like(q)
    events, states = [], []
    for k in range(int(80 / 0.05)):
        out = ctrl.step(q, p, k * 0.05)
        events += out.events
        states.append(out.state)
        if out.through.all():
            break
        u = clamp_norm(out.u, 8.0)
        q = q + p * 0.05 + 0.5 * u * 0.05**2
        p = clamp_norm(p + u * 0.05, 5.0)
    return events, states


def test_pipelined_grants_overlap_and_are_reported_with_queue_order():
    events, states = run_events("pipelined")
    grants = [e for e in events if e["kind"] == "grant"]
    crosses = {e["uav"]: e["t"] for e in events if e["kind"] == "cross"}
    assert len(grants) == 8 and len(crosses) == 8
    # Pipelining: some UAV is granted while the one granted before it at the same hole has not
    # crossed yet, which the paper's scheme never does.
    by_hole = {}
    for g in grants:
        by_hole.setdefault(g["hole"], []).append(g)
    overlap = [b for seq in by_hole.values() for a, b in pairwise(seq) if b["t"] < crosses[a["uav"]]]
    assert overlap and all(g["predicted_gap_m"] is not None for g in overlap)
    queues = [e for e in events if e["kind"] == "queue"]
    assert {e["hole"] for e in queues} == {"A", "B"}
    first = next(e for e in queues if e["hole"] == grants[0]["hole"] and e["t"] <= grants[0]["t"])
    assert grants[0]["uav"] in first["order"]
    seen = set(np.concatenate(states).tolist())
    assert {MotionState.S3, MotionState.S4} <= seen


def test_paper_mode_never_grants_before_the_previous_passer_crossed():
    events, _ = run_events("paper")
    crosses = {e["uav"]: e["t"] for e in events if e["kind"] == "cross"}
    by_hole = {}
    for g in (e for e in events if e["kind"] == "grant"):
        by_hole.setdefault(g["hole"], []).append(g)
    for seq in by_hole.values():
        for a, b in pairwise(seq):
            assert b["t"] >= crosses[a["uav"]]


@pytest.mark.parametrize("bias", [0.0, 0.3, -0.3, 0.5])
def test_a_passer_whose_reported_velocity_is_biased_still_crosses_on_the_axis(bias):
    # PX4 SIH's EKF reported 0.3-0.55 m/s across the axis that its position did not follow;
    # damping that reported velocity settled the passer 2·bias off the axis (0.6 m of its
    # 0.8 m margin; 0.17 m at 0.3 m/s and 0.33 m at 0.5 m/s here, where the σ1 pull helps).
    # The bias is found from the position and taken off: within millimetres of the axis.
    scene = one_hole_scene()
    c = controller(scene, 1)
    q, p = np.array([[20.0, 1.0]]), np.array([[3.0, 0.0]])
    tangent = np.array([0.0, 1.0])
    dt, at_wall = 0.05, None
    for k in range(800):
        out = c.step(q, p + bias * tangent, k * dt)  # what the estimator reports
        u = clamp_norm(out.u, 8.0)
        q_next = q + p * dt + 0.5 * u * dt * dt
        p = clamp_norm(p + u * dt, 5.0)
        if q[0, 0] < 50.0 <= q_next[0, 0]:
            at_wall = float(q_next[0, 1])
        q = q_next
    assert at_wall is not None
    assert abs(at_wall) < 0.08, at_wall
