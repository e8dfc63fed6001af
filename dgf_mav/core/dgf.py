"""The DGF controller (motion states S1–S4 driven by the two games) and the flocking baseline.

Both are one :class:`Controller` interface: ``step(q, p, t, active) -> StepOutput``. The
controller keeps the game state (assignments, who is passing, who is through) between steps,
but no clock and no I/O: the simulator and the ground controller feed it positions and the
mission time, and it is deterministic for the same inputs.

Interpretation (ALGORITHM.md, "what really works"):
- S1/S2 ``uα + uβ + uγ(hole target)``; before the decision every UAV heads for the centroid
  of the next wall's targets (state FLOCK).
- S3 asymmetric: the passing UAV feels no inter-UAV force and aims ``aim_beyond`` past the
  hole centre; everyone else still feels its repulsion. It stays in S3 after crossing until
  it is ``exit_clearance`` past the wall, which keeps the exit clear of the UAVs already
  through (the push-back failure seen at N=50 with close targets).
- S4 ``uα + uβ − cpγ p``: waiting UAVs keep the target's damping and hold still.
- Different groups (hole, wall stage, through or not) interact by α repulsion only.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np
from scipy.optimize import linear_sum_assignment

from dgf_mav.core.flocking import (
    FlockingParams,
    accumulate,
    alpha_pair_terms,
    neighbour_pairs,
    row_norm,
    u_gamma,
)
from dgf_mav.core.games import TABLE_2, TABLE_3, TABLE_4, BimatrixGame, assignment_round, passage_round
from dgf_mav.core.obstacles import Scene


class MotionState(IntEnum):
    FLOCK = 0  # before the first-level game: heading for the targets' centroid
    S1 = 1  # heading for its hole's target (the first hole of its wall)
    S2 = 2  # heading for its hole's target (any other hole of its wall)
    S3 = 3  # granted passage: no inter-UAV force, drawn through the hole
    S4 = 4  # waiting in the hole's queue: no target attraction, damped


@dataclass(frozen=True)
class GameParams:
    decision_distance: float = 40.0
    hole_trigger: float = 10.0
    queue_radius: float = 10.0
    aim_beyond: float = 2.0
    exit_clearance: float = 6.0
    handover: float = 0.0  # next passage is granted once the passer is this far past the wall
                           # (negative: that far before it, so passages overlap)
    wait_attraction: float = 0.0  # S4 target attraction, 0 = the paper's (damping only)
    pass_gain: float = 1.0  # multiplies cqγ for the passing UAV (S3)
    assignment_tables: tuple[BimatrixGame, BimatrixGame] = (TABLE_2, TABLE_3)
    passage_table: BimatrixGame = TABLE_4


@dataclass
class StepOutput:
    u: np.ndarray
    state: np.ndarray
    hole: np.ndarray
    through: np.ndarray
    u_alpha: np.ndarray
    u_beta: np.ndarray
    u_gamma: np.ndarray
    events: list[dict] = field(default_factory=list)


class Controller:
    """DGF (``algo="dgf"``) or Olfati-Saber flocking toward the targets' centroid (``"flocking"``)."""

    def __init__(self, scene: Scene, n: int, *, flocking: FlockingParams = FlockingParams(),
                 game: GameParams = GameParams(), algo: str = "dgf", dt: float = 0.05,
                 wall_keep_out: float = 0.0) -> None:
        if algo not in ("dgf", "flocking"):
            raise ValueError(f"unknown algorithm {algo!r} (use dgf or flocking)")
        self.scene = scene
        self.n = n
        self.params = flocking
        self.game = game
        self.algo = algo
        self.dt = dt
        self.wall_keep_out = wall_keep_out  # > 0: hard floor under uβ (see Scene.wall_barrier)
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
        self._clear_aim = np.array(
            [h.center + scene.walls[h.wall].normal * (game.exit_clearance + game.aim_beyond) for h in scene.holes]
        )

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
        self._update_crossings(q, s, t, events)
        if self.algo == "dgf":
            self._first_level(q, s, active, t, events)
            self._second_level(q, s, active, t, events)
        heading = self._target_hole()
        self._update_states(q, active, heading)
        u_a = self._alpha(q, p, active, heading)
        u_b = self.scene.beta_terms(q, p, self.params, s)
        u_g = self._gamma(q, p, heading)
        u = u_a + u_b + u_g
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

    # -- crossings ------------------------------------------------------------------------
    def _update_crossings(self, q: np.ndarray, s: np.ndarray, t: float, events: list[dict]) -> None:
        prev = self._prev_s
        if prev is None or not ((prev < 0) != (s < 0)).any():
            return
        scene = self.scene
        walls = len(scene.walls)
        for w in range(walls):
            fwd = np.flatnonzero((self.stage == w) & (prev[:, w] < 0) & (s[:, w] >= 0))
            back = np.flatnonzero((self.stage == w + 1) & (prev[:, w] >= 0) & (s[:, w] < 0))
            for idx, forward in ((fwd, True), (back, False)):
                if idx.size == 0:
                    continue
                along = self._crossing_along(q, prev, s, w, idx)
                hole = scene.opening_at(w, along)
                inside = (along >= 0) & (along <= scene.walls[w].length)
                for k, i in enumerate(idx):
                    if not inside[k]:
                        continue  # went around the end of the wall: not a crossing
                    name = scene.holes[hole[k]].name if hole[k] >= 0 else None
                    self._version += 1
                    if forward:
                        self.stage[i] = w + 1
                        self.last_hole[i] = hole[k] if hole[k] >= 0 else self.hole[i]
                        if w + 1 < walls:
                            self.hole[i] = -1
                        events.append({"t": t, "kind": "cross" if hole[k] >= 0 else "wall_crash",
                                       "uav": int(i), "hole": name, "wall": w})
                    else:
                        self.stage[i] = w
                        self.hole[i] = self.last_hole[i]
                        events.append({"t": t, "kind": "pushed_back", "uav": int(i), "hole": name, "wall": w})

    def _crossing_along(self, q: np.ndarray, prev: np.ndarray, s: np.ndarray, w: int, idx: np.ndarray) -> np.ndarray:
        """Along-wall coordinate where the step from the previous position crossed the plane."""
        wall = self.scene.walls[w]
        s0, s1 = prev[idx, w], s[idx, w]
        denom = s0 - s1
        frac = np.where(np.abs(denom) > 1e-12, s0 / np.where(np.abs(denom) > 1e-12, denom, 1.0), 1.0)
        q0 = self._prev_q[idx]
        crossing = q0 + frac[:, None] * (q[idx] - q0)
        return (crossing - wall.start) @ wall.tangent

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
            choice = self._assign(q[todo], holes, counts)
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

    def _assign(self, q: np.ndarray, holes: np.ndarray, counts: np.ndarray) -> np.ndarray:
        """Hole for each UAV: the paper's paired 2×2 game for two holes, balanced otherwise."""
        targets = self.scene.targets[holes]
        if len(holes) == 1:
            return np.full(len(q), holes[0], dtype=np.int16)
        dist = np.linalg.norm(q[:, None, :] - targets[None], axis=2)
        if len(holes) == 2:
            first, second = self.game.assignment_tables
            side = assignment_round(dist[:, 0], dist[:, 1], closer_first=first, closer_second=second)
            counts = counts + np.bincount(side[side >= 0], minlength=2)
            for k in np.flatnonzero(side < 0):  # the odd one out joins the smaller sub-swarm
                pick = int(np.argmin(counts)) if counts[0] != counts[1] else int(np.argmin(dist[k]))
                side[k] = pick
                counts[pick] += 1
            return holes[side].astype(np.int16)
        # More than two holes: balanced assignment by distance (Hungarian method). Every hole
        # is filled to the floor of the fair share first; the remainder goes where it is cheap.
        total = int(counts.sum()) + len(q)
        share = total // len(holes)
        extra_cost = 1e6
        cols, costs = [], []
        for k in range(len(holes)):
            base = max(share - int(counts[k]), 0)
            for slot in range(base + 1):
                cols.append(k)
                costs.append(dist[:, k] + (extra_cost if slot == base else 0.0))
        cost = np.stack(costs, axis=1)
        rows, picked = linear_sum_assignment(cost)
        out = np.empty(len(q), dtype=np.int16)
        out[rows] = holes[np.array(cols)[picked]]
        return out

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
                if self.queue_open[h]:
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
        # Asymmetric S3: a passing UAV ignores the others, they still feel its repulsion. Among
        # passers (one clearing the exit, the next entering) the later grant yields to the
        # earlier one, never the reverse: symmetric repulsion between them blocks the hole.
        seq = self.grant_seq
        recv_i = active[i] & (~passing[i] | (passing[j] & (seq[j] < seq[i])))
        recv_j = active[j] & (~passing[j] | (passing[i] & (seq[i] < seq[j])))
        idx = np.concatenate([i, j])
        vec = np.concatenate([pair * recv_i[:, None], -pair * recv_j[:, None]])
        return accumulate(self.n, idx, vec)

    def _gamma(self, q: np.ndarray, p: np.ndarray, hole: np.ndarray) -> np.ndarray:
        """uγ with a per-UAV target and attraction gain (S4: ``wait_attraction``, S3: ``pass_gain``)."""
        walls = len(self.scene.walls)
        target = self._centroids[np.minimum(self.stage, walls - 1)]
        params = self.params
        if self.algo != "dgf":
            return u_gamma(q, p, target, params)
        has = hole >= 0
        target[has] = self.scene.targets[hole[has]]
        passing = np.flatnonzero(self.pass_hole >= 0)
        if passing.size:
            ph = self.pass_hole[passing]
            crossed = self.stage[passing] > self._hole_wall[ph]
            target[passing] = np.where(crossed[:, None], self._clear_aim[ph], self._aim[ph])
        gain = self._gain_by_state[self.state]
        z = q - target
        pull = z / np.sqrt(1.0 + np.einsum("ij,ij->i", z, z))[:, None]
        return -(params.c_gamma * gain)[:, None] * pull - params.c_gamma_damping * p
