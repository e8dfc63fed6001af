"""The swarms a headless run flies: ideal double integrators (the paper's), or vehicles with a
real autopilot's identified velocity response driven through the flight's own control cycle.

Why the second: the paper's integrators answer an acceleration at once, a PX4 or ArduCopter
answers a velocity setpoint after a delay, at a fraction of the asked speed and with a slow
tail (docs/response-model.md). What passes on the first can touch a wall on the second. Flying
the mock in real time shows that too, but a minute per run; here the same predictor, guidance
and vehicle physics run as fast as numpy allows, with telemetry age, uplink delay and packet
loss, so a change can be judged on dozens of seeds before it meets a real autopilot.

Both plants answer the same two calls: :meth:`control` (the core's step at mission time ``t``,
on what the controller knows) and :meth:`advance` (one control period of true motion).
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from dgf_mav.core import StepOutput
from dgf_mav.core.interface import SwarmController
from dgf_mav.core.vectors import clamp_norm
from dgf_mav.flight.cycle import ControlCycle, CycleInput
from dgf_mav.flight.predictor import bind_braking, bind_profiles, make_predictor
from dgf_mav.identify.profile import load_profile
from dgf_mav.link.dialects import ardupilot, px4
from dgf_mav.mission import Mission
from mock_autopilot.estimate import EstimateError, EstimatorModel
from mock_autopilot.physics import AXIS_VELOCITY, SwarmPhysics
from mock_autopilot.response import load_response

__all__ = ["IdealSwarm", "LinkModel", "ResponseSwarm"]

PHYSICS_RATE = 200.0  # Hz, as the mock steps its vehicles


class IdealSwarm:
    """Double integrators: ``q += p·dt + ½u·dt²; p += u·dt``, with the mission's limits."""

    def __init__(self, mission: Mission, controller: SwarmController, q0: np.ndarray) -> None:
        self.ctrl = controller
        self.dt = mission.control.dt
        self.max_speed, self.max_accel = mission.control.max_speed, mission.control.max_accel
        self.q = q0.copy()
        self.p = np.zeros_like(q0)
        self._u = np.zeros_like(q0)

    def control(self, t: float) -> StepOutput:
        out = self.ctrl.step(self.q, self.p, t)
        self._u = out.u
        return out

    def summary(self) -> dict[str, Any]:
        """What metrics.json says about the vehicles: nothing, they are the paper's."""
        return {}

    def advance(self) -> None:
        dt = self.dt
        u = clamp_norm(self._u, self.max_accel)
        self.q = self.q + self.p * dt + 0.5 * u * dt * dt
        self.p = clamp_norm(self.p + u * dt, self.max_speed)


@dataclass(frozen=True)
class LinkModel:
    """What the MAVLink link does to the loop: telemetry ``age`` when it reaches the ground,
    ``uplink`` delay of a setpoint, independent loss of each telemetry sample and setpoint;
    and what the vehicle's estimator adds to what it reports: ``report_bias`` (std, m/s per
    horizontal axis, correlated over ``report_bias_s``) of its velocity against the rate of its
    own position.

    Why the bias: real PX4 SIH reports a velocity its own position does not follow, 0.13-0.29
    m/s std per axis over ~3 s (benchmarks/crossings.py --bias; ArduCopter SITL 0.01). The
    autopilot flies that estimate, so the vehicle drifts at minus the bias while reporting
    the setpoint. The mock's and the plain sim's estimates are consistent, and passers there
    crossed the wall plane within 0.05 m of the axis where real PX4 crossed up to 0.4 m off."""

    age: float = 0.03
    uplink: float = 0.01
    loss: float = 0.0
    report_bias: float = 0.0
    report_bias_s: float = 3.0

    def __post_init__(self) -> None:
        if not (0.0 <= self.age <= 1.0 and 0.0 <= self.uplink <= 1.0):
            raise ValueError("latencies must be within 0-1 s")
        if not 0.0 <= self.loss < 1.0:
            raise ValueError("loss must be within 0-1 (exclusive)")
        if not (0.0 <= self.report_bias <= 2.0 and 0.1 <= self.report_bias_s <= 60.0):
            raise ValueError("report bias must be within 0-2 m/s, its correlation 0.1-60 s")


class ResponseSwarm:
    """Vehicles hovering at the mission altitude over their spawn points, each answering
    velocity setpoints with a response profile (``px4_sih``, ``ardupilot_copter``, a profile
    file or ``ideal``), flown by the flight's predictor, guidance and control cycle."""

    def __init__(self, mission: Mission, controller: SwarmController, q0: np.ndarray, *, vehicle: str,
                 link: LinkModel = LinkModel(), predictor: str = "model", seed: int = 0) -> None:
        n = len(q0)
        c = mission.control
        self.dt = c.dt
        self.link = link
        self.rng = np.random.default_rng(seed)
        response = load_response(vehicle)  # ValueError names the shipped ones
        self.vehicle, self.predictor_name = vehicle, predictor
        pred = make_predictor(predictor, a_max=min(response.accel_max, c.max_accel),
                              response=mission.vehicle.response)
        # The predictor starts from the profile of the autopilot the vehicles run, as in a flight.
        dialect = "px4" if vehicle == "ideal" else (load_profile(vehicle).autopilot or "px4")
        bind_profiles(pred, [dialect] * n)
        bind_braking(controller, pred, [dialect] * n, max_accel=c.max_accel, max_speed=c.max_speed)
        self.cycle = ControlCycle.for_mission(mission, controller, pred, n)
        # What goes on the wire is the dialect's reading of (v, a): ArduCopter gets velocity only,
        # led by the acceleration. Flying (v, a) as is would be a vehicle no flight ever commands.
        self.dialect = ardupilot() if dialect == "ardupilot" else px4()
        self.max_speed = c.max_speed
        self.phys = phys = SwarmPhysics(n, rate=PHYSICS_RATE)
        for i in range(n):
            phys.set_response(i, response)
            phys.set_armed(i, True)
        phys.time = 10.0  # long past spool-up: the swarm is airborne when the game starts
        phys.armed_at[:] = 0.0
        phys.landed[:] = False
        phys.pos[:, :2] = q0
        phys.pos[:, 2] = -mission.swarm.altitude
        phys.axis_mode[:] = AXIS_VELOCITY
        self._q0 = q0.copy()
        self._substeps = max(1, int(round(self.dt * PHYSICS_RATE)))
        keep = int(np.ceil((link.age + 2 * self.dt) * PHYSICS_RATE)) + 2
        self._history: deque[tuple[float, np.ndarray, np.ndarray]] = deque(maxlen=keep)
        self._history.append((0.0, phys.pos.copy(), phys.vel.copy()))
        self._known = (phys.pos.copy(), phys.vel.copy(), np.zeros(n))  # what the ground last heard
        self._pending: deque[tuple[float, np.ndarray, np.ndarray, np.ndarray]] = deque()
        self._t = 0.0
        # The estimator's report bias, as the mock models it: the physics flies every setpoint
        # less ``phys.vel_bias``, which the reported velocity carries on top of the flown one.
        self._estimator = EstimatorModel(n, EstimateError(report_bias_ms=link.report_bias,
                                                          report_bias_s=link.report_bias_s),
                                         self.rng, report_bias=phys.vel_bias)
        self.telemetry_lost = 0
        self.setpoints_lost = 0

    @property
    def q(self) -> np.ndarray:
        return self.phys.pos[:, :2].copy()

    @property
    def p(self) -> np.ndarray:
        return self.phys.vel[:, :2].copy()

    def _telemetry(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per vehicle the newest sample at least ``age`` old, unless this one was lost."""
        q, v, ts = self._known
        for t_s, pos, vel in reversed(self._history):
            if t_s <= t - self.link.age + 1e-9:
                fresh = self.rng.random(len(ts)) >= self.link.loss
                self.telemetry_lost += int(np.count_nonzero(~fresh))
                q[fresh], v[fresh], ts[fresh] = pos[fresh], vel[fresh], t_s
                break
        return q.copy(), v.copy(), ts.copy()

    def control(self, t: float) -> StepOutput:
        self._t = t
        n = len(self._q0)
        ned, vel, sample_t = self._telemetry(t)
        t_effect = t + self.link.uplink
        everyone = np.ones(n, dtype=bool)
        res = self.cycle.step(CycleInput(phase="dgf", paused=False, ned=ned, vel=vel, sample_t=sample_t,
                                         t_effect=t_effect, t_game=t, active=everyone, in_flight=everyone,
                                         anchor=self._q0, hold_at=self._q0))
        self.cycle.sent(t_effect, res)
        arrives = self.rng.random(n) >= self.link.loss
        self.setpoints_lost += int(np.count_nonzero(~arrives))
        v_sp, a_ff = self._wire(res.v_sp, res.a_ff)
        self._pending.append((t_effect, v_sp, a_ff, arrives))
        assert res.out is not None  # the DGF phase always runs the core
        return res.out

    def _wire(self, v_sp: np.ndarray, a_ff: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.dialect.velocity_lead_s <= 0.0:
            return v_sp, a_ff
        wired = [self.dialect.wire_setpoint(tuple(v), tuple(a), self.max_speed) for v, a in zip(v_sp, a_ff)]
        return np.array([w[1] for w in wired]), np.array([w[2] for w in wired])

    def summary(self) -> dict[str, Any]:
        """metrics.json's ``vehicle``: the response, the predictor and the link flown."""
        link = self.link
        return {"vehicle": {"response": self.vehicle, "predictor": self.predictor_name,
                            "telemetry_age_s": link.age, "uplink_s": link.uplink, "loss": link.loss,
                            "telemetry_lost": self.telemetry_lost, "setpoints_lost": self.setpoints_lost}}

    def advance(self) -> None:
        phys, step = self.phys, 1.0 / PHYSICS_RATE
        for k in range(self._substeps):
            now = self._t + k * step
            while self._pending and self._pending[0][0] <= now + 1e-9:
                _, v_sp, a_ff, ok = self._pending.popleft()
                phys.vel_sp[ok] = v_sp[ok]
                phys.acc_sp[ok] = a_ff[ok]
            if self._estimator.active:
                self._estimator.step(step)
            phys.step(step)
            self._history.append((now + step, phys.pos.copy(), phys.vel + phys.vel_bias))
