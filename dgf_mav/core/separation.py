"""The separation barrier: no pair of UAVs may close faster than the slower of the two can stop.

The flocking potential only pushes back once two UAVs are already close, and on a real vehicle
that answers late (ArduCopter reaches its commanded velocity in about a second and brakes at
under 3 m/s²), so two UAVs that meet head-on in a queue or at the target overshoot the lattice
spacing by metres. The barrier caps each pair's closing speed at the speed from which the pair
can still stop short of ``floor``, given a reaction lag and a deceleration per UAV:

    v·lag + v² / (2·decel) = gap,   gap = distance − floor

and removes any excess of the next velocity (``p + u·dt``) along the pair's axis, half on each
UAV, or all of it on the one that yields: a UAV passing a hole is never pushed (as in S3 it
feels no inter-UAV force), since a sideways push there, on top of a position estimate a few
decimetres off, is a touch of the hole's edge (seen on real PX4). Motion across the axis is left
alone, so UAVs slide past each other instead of stopping. The corrections are repeated on the
corrected velocities until no pair closes too fast: a UAV held off one neighbour must not be
pushed into the next (:func:`limit_closing`).

Pure numpy; the controller applies it after its own terms (see ``Controller.step``), so the
simulator and every flight share it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dgf_mav.core.flocking import neighbour_pairs
from dgf_mav.core.params import MotionState

__all__ = ["Braking", "PASSES", "PASSER_YIELD", "closing_speed_limit", "limit_closing", "stopping_points",
           "yield_shares"]

PASSES = 16  # rounds of corrections per step at most (see limit_closing)
RELAX = 1.5  # over-relaxation of the mean correction (see limit_closing)
PASSER_YIELD = 0.05  # a passer's share against a full 1, once clear of its opening (see yield_shares)


@dataclass
class Braking:
    """What each UAV can do when told to stop: a reaction lag (s) and a deceleration (m/s²).

    The defaults of an ideal double integrator come from the mission's acceleration limit; a
    flight replaces them with the figures of each vehicle's identified response."""

    lag: np.ndarray  # (N,) s
    decel: np.ndarray  # (N,) m/s²

    @classmethod
    def uniform(cls, n: int, lag: float, decel: float) -> "Braking":
        return cls(lag=np.full(n, float(lag)), decel=np.full(n, float(decel)))


def closing_speed_limit(gap: np.ndarray, lag: np.ndarray, decel: np.ndarray) -> np.ndarray:
    """The closing speed from which a pair stops within ``gap`` (0 where ``gap`` ≤ 0)."""
    g = np.maximum(gap, 0.0)
    return decel * (np.sqrt(lag * lag + 2.0 * g / decel) - lag)


def limit_closing(q: np.ndarray, p: np.ndarray, u: np.ndarray, dt: float, floor: float, braking: Braking,
                  active: np.ndarray, reach: float, yields: np.ndarray | None = None,
                  passes: int = PASSES) -> tuple[np.ndarray, int]:
    """``u`` with every active pair's closing speed capped; also how many pairs were capped.

    ``yields`` (N,) marks the UAVs that may be pushed (default all); a pair of which neither
    yields shares the correction.

    Only pairs closer than ``reach`` are looked at: farther apart, no speed the mission allows
    needs capping, and the flocking terms already ignore them.

    Why up to ``passes`` rounds and not one: a UAV held back from one neighbour is pushed into
    another, and in a crowd (the gathering behind a hole at N=100) one round left pairs at
    3.94 m against a 4.45 m floor. Each round applies the corrections again on the corrected
    velocities, a UAV in several capped pairs taking their mean (the plain sum overshoots and
    oscillates in a crowd), over-relaxed by RELAX after the first round (the plain mean settles a
    chain of four behind a passer only after ~30 rounds), until no pair closes faster than it
    may. Sim N=100, seeds 0-4, with ``yield_shares``: least pair 4.42 m.
    """
    idx = np.flatnonzero(active)
    if idx.size < 2:
        return u, 0
    # Only pairs that could be closing too fast at the swarm's fastest relative speed (with room
    # for what the corrections add) are looked at, through the flocking terms' neighbour search:
    # no N² matrix, and a slow crowd costs little however dense it is.
    v_top = 2.0 * float(np.sqrt(np.einsum("ij,ij->i", p[idx] + u[idx] * dt, p[idx] + u[idx] * dt).max()))
    v_top = 1.5 * v_top + 0.5
    lag_top, decel_low = float(braking.lag[idx].max()), float(braking.decel[idx].min())
    reach = min(reach, floor + v_top * lag_top + v_top * v_top / (2.0 * max(decel_low, 1e-6)))
    iu, ju = neighbour_pairs(q[idx], reach)
    if iu.size == 0:
        return u, 0
    gi, gj = idx[iu], idx[ju]
    diff = q[gi] - q[gj]
    r = np.sqrt(np.einsum("ij,ij->i", diff, diff))
    e = diff / np.maximum(r, 1e-9)[:, None]  # unit vector from j to i
    lag = np.maximum(braking.lag[gi], braking.lag[gj])
    decel = np.minimum(braking.decel[gi], braking.decel[gj])
    allowed = closing_speed_limit(r - floor, lag, decel)
    if yields is None:
        share_i = np.full(gi.size, 0.5)
    else:
        wi, wj = yields[gi].astype(float), yields[gj].astype(float)
        both = wi + wj
        share_i = np.where(both > 0, wi / np.maximum(both, 1e-9), 0.5)
    u0 = u
    u = u.copy()
    v = p[gi] + u[gi] * dt - (p[gj] + u[gj] * dt)
    excess0 = -np.einsum("ij,ij->i", v, e) - allowed
    first = int(np.count_nonzero(excess0 > 1e-9))
    if first == 0:
        return u, 0
    work = np.flatnonzero(excess0 > 1e-9)
    for k in range(max(1, passes)):
        if k:
            # A pair's closing speed changes by at most its two UAVs' corrections so far: only
            # pairs within that of their limit can be capped now (most of a crowd's are not).
            dv = np.sqrt(np.einsum("ij,ij->i", u - u0, u - u0)) * dt
            work = np.flatnonzero(excess0 + dv[gi] + dv[gj] > 1e-9)
            wi, wj = gi[work], gj[work]
            v = p[wi] + u[wi] * dt - (p[wj] + u[wj] * dt)
            excess = -np.einsum("ij,ij->i", v, e[work]) - allowed[work]
            hit = excess > 1e-9
            if not hit.any():
                break
            work, excess = work[hit], excess[hit]
        else:
            excess = excess0[work]
        ci, cj = gi[work], gj[work]
        count = np.bincount(np.concatenate([ci, cj]), minlength=u.shape[0])
        scale = (RELAX if k else 1.0) / np.maximum(count, 1)  # the first round exact for a lone pair
        push = (excess / dt)[:, None] * e[work]
        np.add.at(u, ci, (share_i[work] * scale[ci])[:, None] * push)
        np.add.at(u, cj, -((1.0 - share_i[work]) * scale[cj])[:, None] * push)
    return u, first


def yield_shares(state: np.ndarray, pass_hole: np.ndarray, stage: np.ndarray, hole_wall: np.ndarray,
                 s: np.ndarray, clear: float) -> np.ndarray:
    """How much the barrier may push each UAV (its share against a full 1), for ``yields``.

    A passer before its wall or in the opening (``s``, distance past each wall, below
    ``clear``) not at all: a sideways push there is a touch of the hole's edge. One clear of
    the opening a little (``PASSER_YIELD``): when it did not give way at all it drove a chain
    of UAVs gathered near the exit into each other, which no UAV of the chain could stop
    (4.35 m, sim N=100 over seeds 0-4); giving way fully slowed every passer (160.8 → 170 s),
    0.05 keeps the chain apart (4.43 m) for 2 s (162.9 s)."""
    shares = (state != MotionState.S3).astype(float)
    idx = np.flatnonzero((shares == 0.0) & (pass_hole >= 0))
    if idx.size:
        w = hole_wall[pass_hole[idx]]
        past = (stage[idx] > w) & (s[idx, w] > clear)
        shares[idx] = np.where(past, PASSER_YIELD, 0.0)
    return shares


def stopping_points(q: np.ndarray, v: np.ndarray, braking: Braking | None) -> np.ndarray:
    """Where each UAV at ``q`` moving at ``v`` comes to rest if told to stop now: its reaction
    lag at speed, then its deceleration (``q`` itself without braking figures)."""
    q = np.asarray(q, dtype=float)
    if braking is None or len(braking.lag) != len(q):
        return q.copy()
    v = np.asarray(v, dtype=float)
    speed = np.sqrt(np.einsum("ij,ij->i", v, v))
    reach = speed * braking.lag + speed * speed / (2.0 * np.maximum(braking.decel, 1e-6))
    ahead = v / np.maximum(speed, 1e-9)[:, None] * reach[:, None]
    return q + np.where(np.isfinite(ahead), ahead, 0.0)
