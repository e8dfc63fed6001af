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
alone, so UAVs slide past each other instead of stopping. Corrections of every pair are summed
(one Jacobi pass): a UAV squeezed from two sides gets both.

Pure numpy; the controller applies it after its own terms (see ``Controller.step``), so the
simulator and every flight share it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Braking", "closing_speed_limit", "limit_closing"]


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
                  active: np.ndarray, reach: float, yields: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """``u`` with every active pair's closing speed capped; also how many pairs were capped.

    ``yields`` (N,) marks the UAVs that may be pushed (default all); a pair of which neither
    yields shares the correction.

    Only pairs closer than ``reach`` are looked at: farther apart, no speed the mission allows
    needs capping, and the flocking terms already ignore them."""
    idx = np.flatnonzero(active)
    if idx.size < 2:
        return u, 0
    qa = q[idx]
    diff = qa[:, None, :] - qa[None, :, :]  # i minus j
    dist = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
    iu, ju = np.triu_indices(idx.size, k=1)
    r = dist[iu, ju]
    near = r < reach
    if not near.any():
        return u, 0
    iu, ju, r = iu[near], ju[near], r[near]
    e = diff[iu, ju] / np.maximum(r, 1e-9)[:, None]  # unit vector from j to i
    v_next = p[idx] + u[idx] * dt
    closing = -np.einsum("ij,ij->i", v_next[iu] - v_next[ju], e)
    gi, gj = idx[iu], idx[ju]
    lag = np.maximum(braking.lag[gi], braking.lag[gj])
    decel = np.minimum(braking.decel[gi], braking.decel[gj])
    excess = closing - closing_speed_limit(r - floor, lag, decel)
    capped = excess > 0.0
    if not capped.any():
        return u, 0
    gi, gj = gi[capped], gj[capped]
    if yields is None:
        share_i = np.full(gi.size, 0.5)
    else:
        wi, wj = yields[gi].astype(float), yields[gj].astype(float)
        both = wi + wj
        share_i = np.where(both > 0, wi / np.maximum(both, 1e-9), 0.5)
    push = (excess[capped] / dt)[:, None] * e[capped]
    du = np.zeros_like(u)
    np.add.at(du, gi, share_i[:, None] * push)
    np.add.at(du, gj, -(1.0 - share_i)[:, None] * push)
    return u + du, int(capped.sum())
