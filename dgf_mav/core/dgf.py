"""The DGF controller (motion states S1–S4 driven by the two games) and the flocking baseline.

Both are one :class:`Controller` interface: ``step(q, p, t, active) -> StepOutput``. The
controller keeps the game state (assignments, who is passing, who is through) between steps,
but no clock and no I/O: the simulator and the ground controller feed it positions and the
mission time, and it is deterministic for the same inputs.

Interpretation (docs/algorithm.md, "Motion states"):
- S1/S2 ``uα + uβ + uγ(hole target)``; before the decision every UAV heads for the centroid
  of the next wall's targets (state FLOCK).
- S3 asymmetric: the passing UAV feels no inter-UAV force and aims ``aim_beyond`` past the
  hole centre; everyone else still feels its repulsion. It stays in S3 after crossing until
  it is ``exit_clearance`` past the wall, which keeps the exit clear of the UAVs already
  through (the push-back failure seen at N=50 with close targets).
- S4 ``uα + uβ − cpγ p``: waiting UAVs keep the target's damping and hold still.
- Different groups (hole, wall stage, through or not) interact by α repulsion only.

``game.mode`` picks the passage scheme: ``"paper"`` is the above, bit for bit; ``"pipelined"``
(default) keeps the games and states but replaces the one-at-a-time hand-over by lanes, grants
on predicted separation, a hole gate and re-balancing (:mod:`dgf_mav.core.passage`). There,
S4 members are drawn to their lane slot (a moving γ agent) and interact by repulsion and
alignment only, passers in a train also align with the one ahead, and UAVs just out of an
exit lose their cohesion so the next passer can push them on.
"""
from __future__ import annotations

import numpy as np

from dgf_mav.core.assignment import assign_holes
from dgf_mav.core.crossings import update_crossings
from dgf_mav.core.flocking import (
    FlockingParams,
    accumulate,
    alpha_pair_terms,
    neighbour_pairs,
    row_norm,
    u_gamma,
)
from dgf_mav.core.gathering import slot_offsets
from dgf_mav.core.games import passage_round
from dgf_mav.core.obstacles import IN_HOLE_DEPTH, Scene
from dgf_mav.core.params import MODES, GameParams, MotionState, StepOutput
from dgf_mav.core.passage import AxisTracker, Pipeline
from dgf_mav.core.pipelined import pipelined_level
from dgf_mav.core.separation import Braking, limit_closing, yield_shares
from dgf_mav.core.vectors import clamp_norm, within_limit

__all__ = ["Controller", "GameParams", "MotionState", "StepOutput"]  # the last three re-exported


class Controller:
    """DGF (``algo="dgf"``) or Olfati-Saber flocking toward the targets' centroid (``"flocking"``)."""

    def __init__(self, scene: Scene, n: int, *, flocking: FlockingParams = FlockingParams(),
                 game: GameParams = GameParams(), algo: str = "dgf", dt: float = 0.05,
                 wall_keep_out: float = 0.0, separation_floor: float = 0.0,
                 braking: Braking | None = None, max_accel: float = float("inf")) -> None:
        if algo not in ("dgf", "flocking"):
            raise ValueError(f"unknown algorithm {algo!r} (use dgf or flocking)")
        if game.mode not in MODES:
            raise ValueError(f"unknown game mode {game.mode!r} (use pipelined or paper)")
        self.scene = scene
        self.n = n
        self.params = flocking
        self.game = game
        self.algo = algo
        self.dt = dt
        self.wall_keep_out = wall_keep_out  # > 0: hard floor under uβ (see Scene.wall_barrier)
        self.separation_floor = separation_floor  # > 0: pair closing-speed cap (core.separation)
        self.separation_capped = 0  # pair-cycles the cap acted on, for the metrics
        self.max_accel = max_accel  # the vehicles' limit: the barrier's corrections must fit in it
        self.set_braking(braking or Braking.uniform(n, lag=dt, decel=4.0))
        walls, holes = len(scene.walls), len(scene.holes)
        self.stage = np.zeros(n, dtype=np.int16)  # index of the next wall to cross
        self.hole = np.full(n, -1, dtype=np.int16)  # assigned hole on the stage's wall
        self.pass_hole = np.full(n, -1, dtype=np.int16)  # hole being passed (S3), -1 none
        self.last_hole = np.full(n, -1, dtype=np.int16)  # hole used on the last wall crossed
        self.state = np.zeros(n, dtype=np.int8)
        self.decided = np.zeros(walls, dtype=bool)
        self.queue_open = np.zeros(holes, dtype=bool)
        self.passer = np.full(holes, -1, dtype=np.intp)
        self.grant_seq = np.zeros(n, dtype=np.int64)  # order of S3 grants, for passer priority
        self._grants = 0
        self._version = 0  # bumped whenever stage or hole assignments change
        self._cache_version = -1
        self._hole_members: list[np.ndarray] = []
        self._wall_members: list[np.ndarray] = []
        self._queue_dist: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._prev_s: np.ndarray | None = None
        self._prev_q = np.zeros((n, 2))
        self._centroids = np.array([scene.targets[list(w.holes)].mean(axis=0) for w in scene.walls])
        self._gain_by_state = np.ones(5)
        self._gain_by_state[MotionState.S3] = game.pass_gain
        self._gain_by_state[MotionState.S4] = game.wait_attraction
        self._hole_wall = np.array([h.wall for h in scene.holes], dtype=np.int16)
        self._first_of_wall = np.array([scene.walls[h.wall].holes[0] == i for i, h in enumerate(scene.holes)])
        self._aim = np.array([h.center + scene.walls[h.wall].normal * game.aim_beyond for h in scene.holes])
        self._hole_normal = np.array([scene.walls[h.wall].normal for h in scene.holes]).reshape(-1, 2)
        centers = np.array([h.center for h in scene.holes]).reshape(-1, 2)
        self._target_depth = np.einsum("ij,ij->i", scene.targets - centers, self._hole_normal)  # target behind wall
        self._gather_keep = game.exit_clearance + game.aim_beyond + flocking.d  # beyond the passers' exit aim
        self._clear_aim = np.array(
            [h.center + scene.walls[h.wall].normal * (game.exit_clearance + game.aim_beyond) for h in scene.holes]
        ).reshape(-1, 2)
        self.pipelined = game.mode == "pipelined"
        self.pipeline = Pipeline(scene, flocking, game.lane_config(flocking), self._aim.reshape(-1, 2),
                                 self._clear_aim)
        self._axis = AxisTracker(n)
        self._t = 0.0
        self._lane_target = np.full((n, 2), np.nan)
        self._lane_vel = np.zeros((n, 2))  # velocity of each lane member's slot (moving γ agent)
        self._movable = np.ones(n, dtype=bool)  # not yet re-assigned by re-balancing
        self._pred = np.full(n, -1, dtype=np.intp)  # pipelined: UAV granted just before, same hole
        if self.pipelined:
            self._gain_by_state[MotionState.S4] = 1.0  # lane members are drawn to their slot

    def set_braking(self, braking: Braking, max_closing: float = 10.0) -> None:
        """Each UAV's reaction lag and deceleration for the separation barrier (a flight sets
        them from the identified responses); ``max_closing`` bounds the pairs looked at."""
        self.braking = braking
        v = max_closing
        self._separation_reach = self.separation_floor + float(
            np.max(v * braking.lag + v * v / (2.0 * braking.decel)))

    @property
    def hole_names(self) -> list[str]:
        return self.scene.hole_names

    @property
    def through(self) -> np.ndarray:
        return self.stage >= len(self.scene.walls)

    # -- step ---------------------------------------------------------------------------
    def step(self, q: np.ndarray, p: np.ndarray, t: float, active: np.ndarray | None = None) -> StepOutput:
        q = np.asarray(q, dtype=float)
        p = np.asarray(p, dtype=float)
        active = np.ones(self.n, dtype=bool) if active is None else np.asarray(active, dtype=bool)
        events: list[dict] = []
        s = self.scene.signed_distance(q)
        self._s_now = s
        self._t = t
        update_crossings(self, q, s, t, events)
        if self.algo == "dgf":
            self._first_level(q, s, active, t, events)
            if self.pipelined:
                pipelined_level(self, q, p, s, active, t, events)
            else:
                self._second_level(q, s, active, t, events)
        heading = self._target_hole()
        self._update_states(q, active, heading)
        u_a = self._alpha(q, p, active, heading)
        u_b = self.scene.beta_terms(q, p, self.params, s)
        u_g = self._gamma(q, p, heading, s)
        u = u_a + u_b + u_g
        if self.pipelined and self.algo == "dgf":
            u, _ = self.pipeline.gate(q, p, u, s, self.dt, self.stage)
        if self.separation_floor > 0:
            nominal = clamp_norm(u, self.max_accel)  # what the vehicle would do without the barrier
            shares = yield_shares(self.state, self.pass_hole, self.stage, self._hole_wall, s,
                                  IN_HOLE_DEPTH + self.params.d_obstacle)
            u, capped = limit_closing(q, p, nominal, self.dt, self.separation_floor, self.braking, active,
                                      self._separation_reach, yields=shares)
            self.separation_capped += capped
            if capped:
                u = within_limit(u - nominal, nominal, self.max_accel)
        if self.wall_keep_out > 0:
            u, _ = self.scene.wall_barrier(q, p, u, self.dt, keep_out=self.wall_keep_out,
                                           zone=self.params.r_obstacle)
        u[~active] = 0.0
        self._prev_s = s
        self._prev_q = q.copy()
        return StepOutput(
            u=u, state=self.state.copy(), hole=heading, through=self.through.copy(),
            u_alpha=row_norm(u_a), u_beta=row_norm(u_b),
            u_gamma=row_norm(u_g), events=events,
        )

    # -- first-level game -----------------------------------------------------------------
    def _first_level(self, q: np.ndarray, s: np.ndarray, active: np.ndarray, t: float, events: list[dict]) -> None:
        scene = self.scene
        self._refresh_members()
        for w, wall in enumerate(scene.walls):
            members = self._wall_members[w]
            if self.decided[w] and not self._unassigned[w]:
                continue
            members = members[active[members]]
            if members.size == 0:
                continue
            if not self.decided[w]:
                front = -s[members, w].max()
                if front > self.game.decision_distance:
                    continue
                self.decided[w] = True
                events.append({"t": t, "kind": "decision", "wall": w, "front_m": float(front)})
            todo = members[self.hole[members] < 0]
            if todo.size == 0:
                continue
            holes = np.array(wall.holes)
            counts = np.array([np.count_nonzero((self.stage == w) & (self.hole == h)) for h in holes])
            choice = assign_holes(q[todo], scene.targets[holes], holes, counts, self.game.assignment_tables)
            self.hole[todo] = choice
            self._version += 1
            for i, h in zip(todo, choice):
                events.append({"t": t, "kind": "assign", "uav": int(i), "hole": scene.holes[h].name})

    def _refresh_members(self) -> None:
        """Per-wall and per-hole member lists, rebuilt only when assignments or stages change."""
        if self._cache_version == self._version:
            return
        self._cache_version = self._version
        self._wall_members = [np.flatnonzero(self.stage == w) for w in range(len(self.scene.walls))]
        self._unassigned = [bool((self.hole[m] < 0).any()) for m in self._wall_members]
        self._hole_members = [
            np.flatnonzero((self.stage == h.wall) & (self.hole == k)) for k, h in enumerate(self.scene.holes)
        ]

    # -- second-level game ----------------------------------------------------------------
    def _second_level(self, q: np.ndarray, s: np.ndarray, active: np.ndarray, t: float, events: list[dict]) -> None:
        scene = self.scene
        game = self.game
        # A passer leaves S3 once clear of the exit (or stale); its hole is free for the next
        # UAV earlier, as soon as the passer is `handover` past the wall.
        for h in range(len(scene.holes)):
            i = self.passer[h]
            if i < 0:
                continue
            w = scene.holes[h].wall
            crossed = self.stage[i] > w
            if not active[i] or (crossed and s[i, w] >= game.exit_clearance):
                self.pass_hole[i] = -1
            ahead = s[i, w] if crossed else min(s[i, w], 0.0)
            if self.pass_hole[i] < 0 or ahead >= game.handover and (crossed or game.handover < 0):
                self.passer[h] = -1
        for i in np.flatnonzero(self.pass_hole >= 0):  # clearing passers no longer tracked per hole
            h = self.pass_hole[i]
            w = scene.holes[h].wall
            if self.passer[h] != i and (not active[i] or (self.stage[i] > w and s[i, w] >= game.exit_clearance)):
                self.pass_hole[i] = -1
        self._refresh_members()
        self._queue_dist = {}
        for h, hole in enumerate(scene.holes):
            members = self._hole_members[h]
            members = members[active[members]]
            if members.size == 0:
                continue
            dist = row_norm(q[members] - hole.center)
            self._queue_dist[h] = (members, dist)
            if not self.queue_open[h]:
                if dist.min() > game.hole_trigger:
                    continue
                self.queue_open[h] = True
                events.append({"t": t, "kind": "queue_open", "hole": hole.name})
            if self.passer[h] >= 0:
                continue  # the hole is still busy
            waiting = self.pass_hole[members] < 0
            if not waiting.any():
                continue
            cand = members[waiting][np.argmin(dist[waiting])]
            queued = int(np.count_nonzero(dist[waiting] <= game.queue_radius))
            nearest_passes, _others_pass = passage_round(max(queued, 1), nearest_table=game.passage_table)
            if not nearest_passes:
                continue
            self.pass_hole[cand] = h
            self.passer[h] = cand
            self._grants += 1
            self.grant_seq[cand] = self._grants
            events.append({"t": t, "kind": "grant", "uav": int(cand), "hole": hole.name, "queued": queued})

    # -- states and forces ----------------------------------------------------------------
    def _update_states(self, q: np.ndarray, active: np.ndarray, hole: np.ndarray) -> None:
        state = np.zeros(self.n, dtype=np.int8)
        assigned = hole >= 0
        first = np.zeros(self.n, dtype=bool)
        first[assigned] = self._first_of_wall[hole[assigned]]
        state[assigned & first] = MotionState.S1
        state[assigned & ~first] = MotionState.S2
        if self.algo == "dgf":
            radius = self.game.queue_radius
            for h, (members, dist) in self._queue_dist.items():
                if self.queue_open[h] or self.pipelined:
                    wait = members[(dist <= radius) & (self.pass_hole[members] < 0)]
                    state[wait] = MotionState.S4
            state[self.pass_hole >= 0] = MotionState.S3
        state[~active] = self.state[~active]
        self.state = state

    def _target_hole(self) -> np.ndarray:
        """Hole whose target a UAV heads for: its assignment, or the last hole it went through."""
        hole = self.hole.copy()
        done = self.through & (hole < 0)
        hole[done] = self.last_hole[done]
        return hole

    def _groups(self, heading: np.ndarray) -> np.ndarray:
        if self.algo == "flocking":
            return np.zeros(self.n, dtype=np.int64)
        return self.stage.astype(np.int64) * (len(self.scene.holes) + 1) + heading + 1

    def _alpha(self, q: np.ndarray, p: np.ndarray, active: np.ndarray, heading: np.ndarray) -> np.ndarray:
        i, j = neighbour_pairs(q, self.params.r)
        if i.size == 0:
            return np.zeros((self.n, 2))
        grad, rep, cons = alpha_pair_terms(q, p, i, j, self.params)
        groups = self._groups(heading)
        passing = self.pass_hole >= 0
        full = (groups[i] == groups[j]) & active[i] & active[j] & ~passing[i] & ~passing[j]
        pair = np.where(full[:, None], grad + cons, rep)
        if self.pipelined:  # lane members keep apart and align but do not drag each other
            lane = ~np.isnan(self._lane_target[:, 0])
            exit_zone = self._in_exit_zone()
            lane |= exit_zone
            in_lane = (groups[i] == groups[j]) & (lane[i] | lane[j]) & active[i] & active[j]
            pair = np.where(in_lane[:, None], rep + cons, pair)
            # Passers copy the leader's velocity (no spring chain); before the wall only axially (else into the edge)
            ax, early = self.pipeline.normal[self.pass_hole[i]], self.stage <= self._hole_wall[self.pass_hole]
            axial = np.where((early[i] & early[j])[:, None], np.einsum("ij,ij->i", cons, ax)[:, None] * ax, cons)
            pair = np.where((passing[i] & passing[j])[:, None], rep + axial, pair)
        # Asymmetric S3: a passing UAV ignores the others, they still feel its repulsion. Among
        # passers (one clearing the exit, the next entering) the later grant yields to the
        # earlier one, never the reverse: symmetric repulsion between them blocks the hole.
        seq = self.grant_seq
        recv_i = active[i] & (~passing[i] | (passing[j] & (seq[j] < seq[i])))
        recv_j = active[j] & (~passing[j] | (passing[i] & (seq[i] < seq[j])))
        idx = np.concatenate([i, j])
        vec = np.concatenate([pair * recv_i[:, None], -pair * recv_j[:, None]])
        return accumulate(self.n, idx, vec)

    def _in_exit_zone(self) -> np.ndarray:
        """UAVs through a wall by less than the exit clearance plus d: there the group does not
        hold them back (no cohesion), so the next passer can push them on."""
        crossed = self.stage > 0
        if not crossed.any():
            return crossed
        idx = np.flatnonzero(crossed & (self.pass_hole < 0))
        w = self.stage[idx] - 1
        zone = self.game.exit_clearance + self.params.d
        out = np.zeros(self.n, dtype=bool)
        out[idx] = self._s_now[idx, w] < zone
        return out

    def _gamma(self, q: np.ndarray, p: np.ndarray, hole: np.ndarray, s_all: np.ndarray) -> np.ndarray:
        """uγ with a per-UAV target and attraction gain (S4: ``wait_attraction``, S3: ``pass_gain``)."""
        walls = len(self.scene.walls)
        target = self._centroids[np.minimum(self.stage, walls - 1)]
        params = self.params
        if self.algo != "dgf":
            return u_gamma(q, p, target, params)
        has = hole >= 0
        target[has] = self.scene.targets[hole[has]]
        if self.pipelined:
            lane = ~np.isnan(self._lane_target[:, 0])
            target[lane] = self._lane_target[lane]
            # Released passers each aim at their own slot about the target (core.gathering),
            # k-th through a hole at its k-th slot: drawn to one point, a file leaving a hole
            # on its axis was squeezed from both ends to 3.2 m (ArduCopter SITL), and a crowd of
            # 25 pressed pairs below d - δ and reached back to the exit (N=50/100, sim).
            done = np.flatnonzero(self.through & (self.pass_hole < 0) & has & (self.grant_seq > 0))
            if done.size:
                h = hole[done]
                order = np.lexsort((self.grant_seq[done], h))
                hs = h[order]
                first = np.searchsorted(hs, hs)  # index of each hole's first entry in the sorted run
                rank = np.empty(done.size, dtype=np.int64)
                rank[order] = np.arange(done.size) - first
                count = np.bincount(hole[has], minlength=len(self.scene.holes))[h]
                off = slot_offsets(rank, np.maximum(count, rank + 1), self.params.d, self._target_depth[h],
                                   self._gather_keep)
                target[done] += (self.pipeline.tangent[h] * off[:, :1] + self._hole_normal[h] * off[:, 1:])
        passing = np.flatnonzero(self.pass_hole >= 0)
        if passing.size:
            ph = self.pass_hole[passing]
            crossed = self.stage[passing] > self._hole_wall[ph]
            if self.pipelined:
                w = self._hole_wall[ph]
                before = self.pipeline.pass_aim(q[passing], ph, s_all[passing, w], self.game.aim_beyond)
            else:
                before = self._aim[ph]
            target[passing] = np.where(crossed[:, None], self._clear_aim[ph], before)
        gain = self._gain_by_state[self.state]
        z = q - target
        pull = z / np.sqrt(1.0 + np.einsum("ij,ij->i", z, z))[:, None]
        ref = self._lane_vel if self.pipelined else 0.0  # a lane slot is a moving γ agent
        u = -(params.c_gamma * gain)[:, None] * pull - params.c_gamma_damping * (p - ref)
        if self.pipelined:  # passers before their wall: onto the axis (core.passage)
            early = passing[~crossed] if passing.size else passing
            holes = self.pass_hole[early]
            e, v = self.pipeline.lateral(q[early], p[early], holes)
            v = v - self._axis.update(early, e, v, self._t)  # also forgets everyone else
            if early.size:
                u[early] = self.pipeline.onto_axis(holes, e, v, u[early])
        return u
