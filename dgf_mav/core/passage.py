"""Pipelined hole passage: ordered lanes, grants on predicted separation, a hole gate.

The paper's second-level game lets one UAV pass at a time and grants the next only once the
previous one has crossed; the next then starts from rest several metres out, so a hole carries
one UAV every ~6 s although it could carry one every d / cruise seconds. This module keeps the
hole busy without giving up a safety property:

- **Lane.** Every member of a hole's sub-swarm is ranked by its distance to the lane entry
  (``lane_start`` before the hole, on the hole's axis) and drawn to slot ``k`` of a single
  file along the axis, ``lane_spacing`` apart. A slot never lies farther back than the UAV
  already is, so nobody is pulled away from the hole; the file forms during the approach.
- **Grant on prediction.** The lane head is granted passage (S3) as soon as a short
  prediction of it and of every UAV still passing that hole (point-mass model of the S3
  dynamics) keeps them at least ``grant_gap`` apart and never puts both in the hole at once.
  The head therefore starts while its predecessor is still in the hole, and the α repulsion
  from earlier passers (S3 yields to earlier grants) keeps the train spaced at about d.
- **Gate.** A hard floor under the prediction: while a UAV is inside a hole, no other UAV in
  front of that hole's opening may close on the plane (a discrete barrier on approach speed,
  like the wall barrier). So "never two in a hole" holds by construction, also for holes
  wider than the pair spacing.
- **Re-balance.** When one queue of a wall is longer than another by ``rebalance_margin`` or
  more, the UAV of the long queue that the short one can take at the least extra distance is
  re-assigned (the first-level game re-played for the tail).
Pure numpy, no clock: it reads positions and the mission time the controller is given.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dgf_mav.core.flocking import FlockingParams, row_norm
from dgf_mav.core.obstacles import IN_HOLE_DEPTH, Scene

__all__ = ["AxisTracker", "LaneConfig", "Pipeline", "predicted_clearance"]

# A passer's pull onto its hole's axis before the wall (Pipeline.onto_axis): ω = 2 rad/s, ζ = 1.
AXIS_KP = 4.0  # 1/s²
AXIS_KD = 4.0  # 1/s
AXIS_ACCEL_MAX = 2.0  # m/s², at most what the σ1 pull itself gives at pass_gain 2
# A lane head nearer the wall than ALIGN_DEPTH must be nearer the axis than the half-width, down
# to ALIGN_FLOOR of it at the plane: onto_axis needs ~2 s (AXIS_ACCEL_MAX) to bring a UAV in
# from the edge, and one granted at the edge 2.3 m before the wall was stopped by the gate
# there, pushed along the wall by the edge's β term and met the passer behind at 3.89 m (sim N=100).
ALIGN_DEPTH = 4.0  # m
ALIGN_FLOOR = 0.3
LATERAL_WEIGHT = 0.5  # lane order: a metre off the axis counts as half a metre of depth (Pipeline.lane)



@dataclass(frozen=True)
class LaneConfig:
    """Resolved pipelining lengths (metres, seconds); ``None`` in the game keys means 'from d'."""

    lane_start: float
    lane_spacing: float
    grant_gap: float
    horizon: float
    gate_margin: float
    rebalance_margin: int
    train: int
    exit_clearance: float
    queue_radius: float
    pass_gain: float


def predicted_clearance(x: np.ndarray, v: np.ndarray, aim: np.ndarray, gain: np.ndarray, s0: np.ndarray,
                        normal: np.ndarray, params: FlockingParams, horizon: float, *,
                        driven: np.ndarray | None = None, until: float = np.inf,
                        step: float = 0.25) -> tuple[float, bool]:
    """Predict UAV 0 (the candidate) against UAVs 1.. (passers, and UAVs just out of the exit).

    Driven bodies follow ``a = cqγ·gain·σ1(aim − x) − cpγ·v`` (the γ term a passer feels; α and
    β ignored, which is conservative for the follower since the α term only pushes it back);
    the others (``driven`` False) keep their velocity. Distances count while the candidate is
    still short of ``until`` past the wall (where it leaves S3 and flocks again). Returns the
    smallest predicted distance from the candidate to any other body and whether the candidate
    and another were ever predicted inside the hole slab ``|s| < IN_HOLE_DEPTH`` together.
    ``s0`` is each body's signed distance to the hole's wall, ``normal`` its normal.
    """
    x = x.astype(float).copy()
    v = v.astype(float).copy()
    s = s0.astype(float).copy()
    best = float(np.min(row_norm(x[1:] - x[0]))) if len(x) > 1 else np.inf
    both = False
    drive = np.ones(len(x), dtype=bool) if driven is None else driven
    cg = (params.c_gamma * gain * drive)[:, None]
    cp = (params.c_gamma_damping * drive)[:, None]
    for _ in range(int(np.ceil(horizon / step))):
        z = aim - x
        a = cg * z / np.sqrt(1.0 + np.einsum("ij,ij->i", z, z))[:, None] - cp * v
        dx = v * step + 0.5 * a * step * step
        x += dx
        v += a * step
        s += dx @ normal
        if s[0] >= until:
            break
        best = min(best, float(np.min(row_norm(x[1:] - x[0]))))
        inside = np.abs(s) < IN_HOLE_DEPTH
        if inside[0] and inside[1:].any():
            both = True
    return best, both


class Pipeline:
    """Lane ranks, slot targets, grants and the gate for every hole (one per controller)."""

    def __init__(self, scene: Scene, params: FlockingParams, cfg: LaneConfig, aim: np.ndarray,
                 clear_aim: np.ndarray) -> None:
        self.scene = scene
        self.params = params
        self.cfg = cfg
        self.center = np.array([h.center for h in scene.holes]).reshape(-1, 2)
        self.normal = np.array([scene.walls[h.wall].normal for h in scene.holes]).reshape(-1, 2)
        self.tangent = np.array([scene.walls[h.wall].tangent for h in scene.holes]).reshape(-1, 2)
        self.wall = np.array([h.wall for h in scene.holes], dtype=np.intp)
        self.half_width = np.array([h.width / 2 for h in scene.holes])
        self.entry = self.center - self.normal * cfg.lane_start
        self.aim = aim
        self.cruise = params.c_gamma / params.c_gamma_damping
        self.clear_aim = clear_aim
        self.order: list[np.ndarray] = [np.empty(0, dtype=np.intp) for _ in scene.holes]  # last reported

    # -- lane -------------------------------------------------------------------------------
    def lane(self, h: int, q: np.ndarray, s_w: np.ndarray, members: np.ndarray,
             leader: tuple[float, float] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Members in lane order (nearest the hole along the lane first), slot points and velocities.

        "Nearest" is depth before the wall plus half the offset across the axis
        (``LATERAL_WEIGHT``), not the straight distance: the head is granted only once it is in
        front of the opening, and a head 3.5 m off the axis with the next UAV on the axis just
        behind it could not get there past it (sim seed 4: the hole stood idle 8 s). N=8 mean
        over seeds 0-4 40.4 → 37.5 s; N=28, 24, 16, 12 and 50 the same or faster, N=50 the same
        least pair (4.44 m); at N=100 158.4 → 161.9 s (docs/algorithm.md); weights 1 and 0.25
        were worse.

        Slot ``k`` lies ``lane_start + k·lane_spacing`` before the hole on its axis. While the
        lane's ``leader`` (the last UAV granted, as ``(depth before the wall, speed along the
        normal)``) is farther back than that, the slots trail it instead, ``(k+1)·lane_spacing``
        behind, and move with it: the file follows the train at its speed instead of standing
        at fixed slots and starting from rest after every grant. A slot does not lie farther
        back than the UAV already is (nor inside the hole's slab): a UAV ahead of its slot only
        moves onto the axis and waits for the file in front of it to advance, unless that would
        leave less than a spacing to the slot ahead of it. One nearer the wall than the
        ``leader`` waits beside the axis, at least d off it, until the passers are by."""
        if members.size == 0:
            return members, np.empty((0, 2)), np.empty((0, 2))
        rel = q[members] - self.center[h]
        dist = np.abs(rel @ self.normal[h]) + LATERAL_WEIGHT * np.abs(rel @ self.tangent[h])
        rank = np.argsort(dist, kind="stable")
        order = members[rank]
        cfg = self.cfg
        k = np.arange(order.size)
        depth_slot = cfg.lane_start + cfg.lane_spacing * k
        speed = np.zeros(order.size)
        if leader is not None:
            trail = leader[0] + cfg.lane_spacing * (k + 1)
            moving = trail > depth_slot
            depth_slot = np.where(moving, trail, depth_slot)
            speed = np.where(moving, max(leader[1], 0.0), 0.0)
        depth_own = np.maximum(-s_w[order], IN_HOLE_DEPTH + cfg.gate_margin)
        capped = depth_own < depth_slot
        depth = np.where(capped, depth_own, depth_slot)
        # Keep each slot a spacing behind the one ahead even where a UAV is capped at its own
        # place: otherwise one waiting on the axis abreast of the head holds the head's way in.
        chained = np.maximum.accumulate(depth - cfg.lane_spacing * k) + cfg.lane_spacing * k
        capped &= chained <= depth
        depth = chained
        speed = np.where(capped, 0.0, speed)
        slots = self.center[h] - self.normal[h] * depth[:, None]
        if leader is not None:
            # A member nearer the wall than the last passer (it came in from the side after that
            # grant) waits beside the axis, not on it: on the axis it stood in the passers' way
            # at the wall, where neither could give way (sim N=100: 3.96 m).
            lat = rel[rank] @ self.tangent[h]
            ahead = depth_own < leader[0]
            side = np.where(lat >= 0.0, 1.0, -1.0) * np.maximum(np.abs(lat), self.params.d)
            slots = slots + self.tangent[h] * np.where(ahead, side, 0.0)[:, None]
        return order, slots, speed[:, None] * self.normal[h][None]

    # -- grant ------------------------------------------------------------------------------
    def may_grant(self, h: int, cand: int, passers: np.ndarray, q: np.ndarray, p: np.ndarray,
                  s_w: np.ndarray, beyond: np.ndarray) -> tuple[bool, float]:
        """Whether ``cand`` may start passing hole ``h`` now, and the predicted gap (m).

        No distance trigger: the head of the lane is granted once it is in front of the
        opening and the prediction keeps the gap, so it flies on at cruise instead of slowing
        for its slot and waiting for the paper's trigger (measured: N=8 45.0 → 41.3 s, N=28
        62.2 → 60.6 s mean over seeds 0-4 with the trigger widened to 30 m). ``beyond`` are UAVs
        already past the wall and out of S3: those near the exit are predicted too (at their
        velocity), so a congested exit slows the grants down to what the group there absorbs
        instead of letting a passer, which ignores them, run into them."""
        cfg = self.cfg
        if not self.aligned(h, q[cand]):
            return False, float("nan")
        rel = q[beyond] - self.center[h]
        near_exit = beyond[(rel @ self.normal[h] < cfg.exit_clearance + self.params.d)
                           & (np.abs(rel @ self.tangent[h]) < self.half_width[h] + self.params.d)]
        others = np.concatenate([passers, near_exit])
        if others.size == 0:
            return True, float("inf")
        if row_norm(q[others] - q[cand]).min() < cfg.grant_gap:
            return False, float("nan")  # already too close: no need to look ahead
        idx = np.concatenate([[cand], others])
        # Passers are released to their target once clear of the exit and keep going: predict
        # them (and the candidate) toward a point far past the hole rather than the S3 aim.
        far = cfg.exit_clearance + cfg.horizon * self.cruise
        aim = np.repeat(self.center[h:h + 1] + self.normal[h:h + 1] * far, idx.size, axis=0)
        gain = np.full(idx.size, cfg.pass_gain)
        driven = np.arange(idx.size) <= passers.size
        gap, both = predicted_clearance(q[idx], p[idx], aim, gain, s_w[idx], self.normal[h], self.params,
                                        cfg.horizon, driven=driven, until=cfg.exit_clearance)
        return (gap >= cfg.grant_gap and not both), gap

    def pass_aim(self, q: np.ndarray, holes: np.ndarray, s_w: np.ndarray, aim_beyond: float) -> np.ndarray:
        """S3 aim before the wall: a point on the hole's axis ``lane_start`` ahead of the UAV
        (at most the exit aim past the hole), so a passer converges onto the axis while it
        advances instead of cutting diagonally toward the hole's edge, and the aim stays far
        enough ahead that σ1 keeps it at cruise speed through the opening."""
        depth = np.maximum(-s_w - self.cfg.lane_start, -(aim_beyond + self.cfg.exit_clearance))
        return self.center[holes] - self.normal[holes] * depth[:, None]

    def onto_axis(self, holes: np.ndarray, e: np.ndarray, v: np.ndarray, u_gamma: np.ndarray) -> np.ndarray:
        """A passer's γ with its lateral part (across the hole's axis) replaced by a critically
        damped pull onto the axis; ``e``, ``v``: its offset from the axis and velocity across it
        (:meth:`lateral`, the velocity less its :class:`AxisTracker` bias).

        The σ1 pull toward an aim a few metres ahead gives the lateral motion a natural
        frequency of ~0.45 rad/s at ζ ≈ 0.6: a passer granted near the edge of the opening and
        drifting across it overshoots the axis by about its lateral speed times a second, which
        on a vehicle with PX4's sluggish response put it into the far edge of a 3.6 m hole. A PD
        with ζ = 1 settles without overshoot.

        Why ω = 2 rad/s and not 1: real PX4 SIH reports a velocity its own position does not
        follow (0.13-0.29 m/s std, ~3 s correlation). :class:`AxisTracker` finds that bias a
        second late, and what is left pushes the passer off the axis by about
        (1 + KD·τ)/KP times the bias's rate: at ω = 1 real passers crossed the plane up to
        0.4 m off by estimate (0.7 m by truth, 0.1 m from the edge); at ω = 2, 0.05-0.11 m on
        average and at least 0.42 m from the edge by truth. The response profiles' lags (PX4
        0.55 s, ArduCopter 0.81 s) leave it stable (``dgf-mav sim --vehicle ... --report-bias``)."""
        t = self.tangent[holes]
        now = np.einsum("ij,ij->i", u_gamma, t)
        want = np.clip(-(AXIS_KP * e + AXIS_KD * v), -AXIS_ACCEL_MAX, AXIS_ACCEL_MAX)
        return u_gamma + (want - now)[:, None] * t

    def lateral(self, q: np.ndarray, p: np.ndarray, holes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(offset from the axis, velocity across it) of UAVs at ``q`` moving at ``p``."""
        t = self.tangent[holes]
        return np.einsum("ij,ij->i", q - self.center[holes], t), np.einsum("ij,ij->i", p, t)

    def aligned(self, h: int, q: np.ndarray) -> bool:
        """Whether a UAV at ``q`` is in front of the opening: within its half-width of the axis,
        and nearer the axis than that once it is within ``ALIGN_DEPTH`` of the wall.

        Only such a lane head is granted: granting one off to the side sends it diagonally at
        the hole's edge (a funnel of 0.25-0.5 m per metre of depth was measured slower)."""
        rel = q - self.center[h]
        depth = max(-float(rel @ self.normal[h]), 0.0)
        allowed = self.half_width[h] * min(1.0, max(ALIGN_FLOOR, depth / ALIGN_DEPTH))
        return bool(abs(rel @ self.tangent[h]) <= allowed)

    # -- gate -------------------------------------------------------------------------------
    def gate(self, q: np.ndarray, p: np.ndarray, u: np.ndarray, s: np.ndarray, dt: float,
             stage: np.ndarray, tau: float = 0.5) -> tuple[np.ndarray, int]:
        """While a hole holds a UAV, limit every other UAV's approach speed toward the slab in
        front of that opening so it cannot enter; returns the new ``u`` and how many UAVs it
        slowed. ``stage`` (next wall to cross) picks the UAVs still in front of each wall."""
        occ = self.scene.in_hole(q, s)
        busy = np.flatnonzero(np.bincount(occ[occ >= 0], minlength=len(self.scene.holes)) > 0) \
            if (occ >= 0).any() else np.empty(0, dtype=np.intp)
        slowed = 0
        if busy.size == 0:
            return u, 0
        u = u.copy()
        limit = IN_HOLE_DEPTH + self.cfg.gate_margin
        for h in busy:
            w = self.wall[h]
            depth = -s[:, w]
            lateral = np.abs((q - self.center[h]) @ self.tangent[h])
            rows = np.flatnonzero((stage == w) & (occ != h) & (depth >= IN_HOLE_DEPTH) & (depth < limit + 4.0)
                                  & (lateral < self.half_width[h] + 1.0))
            if rows.size == 0:
                continue
            n = self.normal[h]
            approach = (p[rows] + u[rows] * dt) @ n
            allowed = np.maximum(depth[rows] - limit, 0.0) / tau
            excess = approach - allowed
            hit = excess > 0
            if hit.any():
                u[rows[hit]] -= n[None] * (excess[hit] / dt)[:, None]
                slowed += int(hit.sum())
        return u, slowed

    # -- re-balance -------------------------------------------------------------------------
    def rebalance(self, holes: tuple[int, ...], queues: dict[int, np.ndarray], remaining: dict[int, int],
                  q: np.ndarray, movable: np.ndarray) -> tuple[int, int] | None:
        """``(uav, new hole)`` that evens the queues of one wall, or None if they are even enough.

        ``remaining`` counts each hole's members not yet through (passers included), so a grant
        made a moment earlier at one hole does not look like a longer queue at the other. Only
        the tail of the long queue (beyond the short one's length) is considered, each UAV is
        moved at most once (``movable``), and only if its extra distance is below what the
        waiting saves (queue difference × lane spacing), so nobody is sent across for nothing.
        """
        if len(holes) < 2:
            return None
        long_h = max(holes, key=lambda h: (remaining[h], -h))
        short_h = min(holes, key=lambda h: (remaining[h], h))
        diff = remaining[long_h] - remaining[short_h]
        if diff < self.cfg.rebalance_margin:
            return None
        queue = queues[long_h]
        tail = queue[max(queue.size - (diff - 1), 1):]
        tail = tail[movable[tail]]
        if tail.size == 0:
            return None
        extra = row_norm(q[tail] - self.entry[short_h]) - row_norm(q[tail] - self.entry[long_h])
        k = int(np.argmin(extra))
        if extra[k] >= (diff - 1) * self.cfg.lane_spacing:
            return None
        return int(tail[k]), int(short_h)


class AxisTracker:
    """Per UAV, the bias of its reported lateral velocity against the motion of its reported
    position while it passes a hole.

    Why: a vehicle's estimator can report a velocity that its own position does not follow
    for seconds (PX4 SIH's EKF: 0.3 m/s std across the axis, 0.55 m/s measured at a crossing).
    The axis pull's damping then cancels the position error it should correct: with a bias b
    the passer settles 2·b off the axis (0.6 m of the 0.8 m a 2 m UAV has in a 3.6 m hole, a
    wall contact on truth). The position, corrected by GNSS, is the better witness over
    seconds; a slow low-pass of (reported − position-derived) velocity finds b and the pull
    damps the motion that really happens. On exact states b stays 0."""

    def __init__(self, n: int, tau: float = 1.0) -> None:
        self.tau = tau
        self.bias = np.zeros(n)
        self._prev_e = np.full(n, np.nan)
        self._prev_v = np.zeros(n)
        self._prev_t = np.full(n, np.nan)

    def update(self, idx: np.ndarray, e: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """The bias of UAVs ``idx`` (lateral offsets ``e``, reported velocities ``v``) at ``t``;
        everyone else is forgotten, so a new passer starts from no bias."""
        keep = np.zeros(len(self.bias), dtype=bool)
        keep[idx] = True
        self.bias[~keep] = 0.0
        self._prev_e[~keep] = np.nan
        dt = t - self._prev_t[idx]
        ok = np.isfinite(self._prev_e[idx]) & (dt > 1e-3) & (dt < 0.5)
        if ok.any():
            rows = idx[ok]
            moved = (e[ok] - self._prev_e[rows]) / dt[ok]
            reported = 0.5 * (v[ok] + self._prev_v[rows])  # over the same interval
            k = np.minimum(dt[ok] / self.tau, 1.0)
            self.bias[rows] += (reported - moved - self.bias[rows]) * k
        self._prev_e[idx] = e
        self._prev_v[idx] = v
        self._prev_t[idx] = t
        return self.bias[idx]
