"""The pipelined second level: lanes behind each hole, re-balancing, grants on predicted separation.

Played once per step in place of the paper's one-at-a-time hand-over (``game.mode:
pipelined``). It only books who queues where and who may pass; the geometry (lane slots,
the separation a grant must keep, the hole gate) is :class:`~dgf_mav.core.passage.Pipeline`'s.
A passer keeps its grant until it is ``exit_clearance`` past its wall, so the next one may be
granted while it is still in the hole only when their predicted distance allows it.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from dgf_mav.core.flocking import row_norm

if TYPE_CHECKING:
    from dgf_mav.core.dgf import Controller

__all__ = ["pipelined_level"]


def pipelined_level(ctrl: Controller, q: np.ndarray, p: np.ndarray, s: np.ndarray, active: np.ndarray, t: float,
                    events: list[dict]) -> None:
    """Release passers that are clear of their exit, lay out each hole's lane, move the tail
    of a longer queue to a shorter one, and grant the head of each lane when it is safe."""
    scene, pipe, cfg = ctrl.scene, ctrl.pipeline, ctrl.pipeline.cfg
    for i in np.flatnonzero(ctrl.pass_hole >= 0):
        w = ctrl._hole_wall[ctrl.pass_hole[i]]
        if not active[i] or (ctrl.stage[i] > w and s[i, w] >= cfg.exit_clearance):
            ctrl.pass_hole[i] = -1
    ctrl._refresh_members()
    ctrl._lane_target[:] = np.nan
    ctrl._lane_vel[:] = 0.0
    ctrl._queue_dist = {}
    for w, wall in enumerate(scene.walls):
        if not ctrl.decided[w] or ctrl._wall_members[w].size == 0:
            continue
        queues, slots, vel = {}, {}, {}
        for h in wall.holes:
            members = ctrl._hole_members[h]
            members = members[active[members] & (ctrl.pass_hole[members] < 0)]
            passers = np.flatnonzero(ctrl.pass_hole == h)
            leader = None
            if passers.size:
                lead = passers[np.argmax(ctrl.grant_seq[passers])]
                leader = (float(-s[lead, w]), float(p[lead] @ pipe.normal[h]))
            queues[h], slots[h], vel[h] = pipe.lane(h, q, s[:, w], members, leader)
        remaining = {h: int(np.count_nonzero(active[ctrl._hole_members[h]])) for h in wall.holes}
        beyond = np.flatnonzero((ctrl.stage > w) & (ctrl.pass_hole < 0) & active)
        move = pipe.rebalance(wall.holes, queues, remaining, q, ctrl._movable)
        if move is not None:
            i, h_new = move
            ctrl.hole[i] = h_new
            ctrl._movable[i] = False
            ctrl._version += 1
            events.append({"t": t, "kind": "assign", "uav": i, "hole": scene.holes[h_new].name,
                           "rebalance": True})
        for h in wall.holes:
            order = queues[h]
            if order.size == 0:
                continue
            ctrl._lane_target[order] = slots[h]
            ctrl._lane_vel[order] = vel[h]
            ctrl._queue_dist[h] = (order, row_norm(q[order] - pipe.entry[h]))
            if not np.array_equal(order, pipe.order[h]):
                pipe.order[h] = order
                events.append({"t": t, "kind": "queue", "hole": scene.holes[h].name, "order": order.tolist()})
            cand = int(order[0])
            if move is not None and cand == move[0]:
                continue
            passers = np.flatnonzero(ctrl.pass_hole == h)
            if np.count_nonzero(ctrl.stage[passers] == w) >= cfg.train:
                continue
            ok, gap = pipe.may_grant(h, cand, passers, q, p, s[:, w], beyond)
            if not ok:
                continue
            if not ctrl.queue_open[h]:
                ctrl.queue_open[h] = True
                events.append({"t": t, "kind": "queue_open", "hole": scene.holes[h].name})
            ctrl.pass_hole[cand] = h
            ctrl._pred[cand] = ctrl.passer[h]
            ctrl.passer[h] = cand
            ctrl._grants += 1
            ctrl.grant_seq[cand] = ctrl._grants
            events.append({"t": t, "kind": "grant", "uav": cand, "hole": scene.holes[h].name,
                           "queued": int(order.size), "passing": int(passers.size),
                           "predicted_gap_m": None if not np.isfinite(gap) else round(gap, 3)})
