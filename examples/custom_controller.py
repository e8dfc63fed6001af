"""Fly your own swarm algorithm with dgf-mav: in the simulator and over MAVLink, unchanged.

A controller is any object with ``hole_names`` and ``step(q, p, t, active) -> StepOutput``
(:class:`dgf_mav.SwarmController`). Everything around it is the same as for DGF: in ``sim``
the double-integrator plant and the same metrics; over MAVLink the predictor, guidance, the
safety envelope (geofence, altitude, separation), the vehicle-side backstops and the record.

This one is deliberately simple — no games, no flocking: every UAV picks the nearest hole of
the next wall, lines up in front of it, flies through, and goes on to the target of the last
hole it used; a short-range repulsion keeps the UAVs apart. Run it::

    python examples/custom_controller.py missions/two_holes.yaml            # sim
    python examples/custom_controller.py missions/two_holes.yaml --fly      # embedded mock swarm
"""
from __future__ import annotations

import argparse
import asyncio
import sys

import numpy as np

from dgf_mav import Flight, FlightOptions, StepOutput, load_mission, run_sim


class WaypointController:
    """Nearest hole, line up, through, on to the target: one wall after the other."""

    def __init__(self, mission, n: int, *, speed: float = 3.0, keep_apart: float = 4.5) -> None:
        self.n = n
        self.speed = min(speed, mission.control.max_speed)
        self.keep_apart = keep_apart
        self.holes = mission.holes
        self.walls = []  # (start, unit along, unit normal toward the far side, hole indices)
        start_side = np.asarray(mission.swarm.spawn.center, float)
        k = 0
        for wall in mission.walls:
            a, b = np.asarray(wall.start, float), np.asarray(wall.end, float)
            along = (b - a) / np.linalg.norm(b - a)
            normal = np.array([-along[1], along[0]])
            if np.dot(start_side - a, normal) > 0:
                normal = -normal
            self.walls.append((a, along, normal, list(range(k, k + len(wall.holes)))))
            k += len(wall.holes)
            start_side = a + normal  # the next wall is approached from this one's far side
        self.targets = {name: np.asarray(p, float) for name, p in mission.targets.items()}
        self.stage = np.zeros(n, dtype=int)  # next wall to cross
        self.hole = np.full(n, -1, dtype=np.int16)  # hole chosen on that wall
        self.last_hole = np.full(n, -1, dtype=np.int16)

    @property
    def hole_names(self) -> list[str]:
        return [h.name for h in self.holes]

    def step(self, q: np.ndarray, p: np.ndarray, t: float, active: np.ndarray | None = None) -> StepOutput:
        n = self.n
        active = np.ones(n, dtype=bool) if active is None else active
        self._advance(q, active)
        goal = np.array(q, dtype=float)
        for i in np.flatnonzero(active):
            if self.stage[i] < len(self.walls):
                goal[i] = self._wall_goal(i, q, active)
            else:
                name = self.holes[self.last_hole[i]].name if self.last_hole[i] >= 0 else None
                goal[i] = self.targets.get(name, np.mean(list(self.targets.values()), axis=0))
        d = goal - q
        dist = np.linalg.norm(d, axis=1, keepdims=True)
        v_des = d / np.maximum(dist, 1e-9) * np.minimum(self.speed, 0.8 * dist)
        u = 2.0 * (v_des - p) + self._repulsion(q, active)
        u[~active] = 0.0
        zeros = np.zeros(n)
        return StepOutput(u=u, state=np.zeros(n, dtype=np.int8), hole=self.hole.copy(),
                          through=self.stage >= len(self.walls), u_alpha=zeros, u_beta=zeros,
                          u_gamma=np.linalg.norm(u, axis=1))

    def _advance(self, q: np.ndarray, active: np.ndarray) -> None:
        """Who crossed their wall, and a hole for whoever has none (nearest, with a penalty per
        UAV already queued there, so the swarm spreads over the holes)."""
        for i in np.flatnonzero(active & (self.stage < len(self.walls))):
            a, along, normal, holes = self.walls[self.stage[i]]
            if self.hole[i] >= 0 and np.dot(q[i] - a, normal) > 1.0:
                self.last_hole[i], self.hole[i] = self.hole[i], -1
                self.stage[i] += 1
        for i in np.flatnonzero(active & (self.stage < len(self.walls)) & (self.hole < 0)):
            holes = self.walls[self.stage[i]][3]
            load = {h: int(((self.hole == h) & active).sum()) for h in holes}
            self.hole[i] = min(holes, key=lambda h: np.linalg.norm(np.asarray(self.holes[h].center) - q[i])
                               + 8.0 * load[h])

    def _wall_goal(self, i: int, q: np.ndarray, active: np.ndarray) -> np.ndarray:
        a, along, normal, _ = self.walls[self.stage[i]]
        h = self.hole[i]
        center = np.asarray(self.holes[h].center, float)
        queue = np.flatnonzero((self.hole == h) & active)
        rank = int((np.linalg.norm(q[queue] - center, axis=1) < np.linalg.norm(q[i] - center)).sum())
        if rank > 0:  # single file: wait behind the ones nearer the hole
            return center - (4.0 + 4.0 * rank) * normal
        depth = float(np.dot(q[i] - a, normal))  # < 0 before the wall
        lateral = abs(float(np.dot(q[i] - center, along)))
        if depth < -0.5 and lateral > 0.4:  # not lined up yet: the point 4 m in front of the hole
            return center - 4.0 * normal
        return center + 3.0 * normal

    def _repulsion(self, q: np.ndarray, active: np.ndarray) -> np.ndarray:
        diff = q[:, None, :] - q[None, :, :]
        dist = np.linalg.norm(diff, axis=2)
        near = (dist < self.keep_apart) & (dist > 1e-6) & active[None, :] & active[:, None]
        push = np.where(near[..., None], diff / np.maximum(dist, 1e-6)[..., None] ** 2, 0.0)
        return 25.0 * push.sum(axis=1)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mission")
    ap.add_argument("--n", type=int, default=4)
    ap.add_argument("--fly", action="store_true", help="fly the embedded mock swarm over MAVLink instead")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    mission = load_mission(args.mission).with_overrides(**{"swarm.count": args.n})
    if not args.fly:
        metrics = run_sim(mission, controller=WaypointController, out_dir=args.out)
    else:
        from dgf_mav.flight.embedded import EmbeddedSwarm

        async def fly() -> dict:
            async with EmbeddedSwarm(args.mission, args.n, time_scale=2.0) as swarm:
                return await Flight(mission, swarm.endpoints, options=FlightOptions(time_scale=2.0),
                                    controller=WaypointController, out_dir=args.out).run()
        metrics = asyncio.run(fly())
    print(f"passed {metrics['passed']}/{metrics['n']}, wall crashes {metrics['wall_crashes']}, "
          f"collisions {metrics['collisions']}, success {metrics['success']}")
    return 0 if metrics["success"] else 1


if __name__ == "__main__":
    sys.exit(main())
