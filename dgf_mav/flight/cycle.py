"""One control cycle as a pure function of arrays: snapshot → predict → core → guidance →
envelope → setpoints. No sockets, no clock, no asyncio: time comes in as numbers, so a test
can drive it with arrays and the flight wraps it with I/O.

Why predict first: setpoints take effect one uplink delay from now, on a vehicle whose
telemetry is already some tens of ms old. The core decides on where each vehicle *will be*
when the setpoint lands (``t_effect``), which is what keeps DGF safe at 30 ms of latency.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dgf_mav.core import Controller, StepOutput
from dgf_mav.flight.guidance import Guidance, Limits
from dgf_mav.flight.predictor import Predictor
from dgf_mav.flight.safety import SafetyEnvelope
from dgf_mav.mission import Mission

__all__ = ["ControlCycle", "CycleInput", "CycleResult"]


@dataclass
class CycleInput:
    phase: str  # "arming" | "climb" | "dgf" | "hold" | ...
    paused: bool
    ned: np.ndarray  # (N,3) measured positions, mission frame
    vel: np.ndarray  # (N,3) measured velocities
    sample_t: np.ndarray  # (N,) mission time each sample was taken on the vehicle
    t_effect: float  # mission time the setpoints computed now will take effect
    t_game: float  # DGF game time (mission time minus pauses, from the DGF start)
    active: np.ndarray  # (N,) in the game
    in_flight: np.ndarray  # (N,) armed by us
    anchor: np.ndarray  # (N,2) where to hold during arming/climb
    hold_at: np.ndarray  # (N,2) where to hold while paused


@dataclass
class CycleResult:
    v_sp: np.ndarray  # (N,3) NED velocity setpoints
    a_ff: np.ndarray  # (N,3) acceleration feed-forward
    q_pred: np.ndarray
    v_pred: np.ndarray
    out: StepOutput | None  # the core's output in the DGF phase
    events: list[dict[str, Any]] = field(default_factory=list)


class ControlCycle:
    """The stateful pieces of a cycle (predictor history, the core's games), stepped together."""

    def __init__(self, controller: Controller, predictor: Predictor, guidance: Guidance, n: int) -> None:
        self.controller = controller
        self.predictor = predictor
        self.guidance = guidance
        self.n = n
        self.envelope: SafetyEnvelope | None = None  # set at climb-out, from where the vehicles are
        self._trim = np.zeros((n, 2))  # the position hold's integral, per vehicle (m/s)
        self._trim_anchor: np.ndarray | None = None  # the anchor it was built for

    @classmethod
    def for_mission(cls, mission: Mission, controller: Controller, predictor: Predictor, n: int) -> "ControlCycle":
        """The cycle a flight and the response sim both fly: guidance within the mission's
        speed, acceleration and altitude limits, shaped by the predictor's vehicle response."""
        c, s = mission.control, mission.safety
        guidance = Guidance(Limits(dt=c.dt, max_speed=c.max_speed, max_accel=c.max_accel,
                                   altitude=mission.swarm.altitude, min_altitude=s.min_altitude,
                                   max_altitude=s.max_altitude), response=predictor)
        return cls(controller, predictor, guidance, n)

    def step(self, x: CycleInput) -> CycleResult:
        n = self.n
        q_pred, v_pred = self.predictor.predict(x.ned, x.vel, x.sample_t, x.t_effect)
        alt_pred = -q_pred[:, 2]
        v_sp = np.zeros((n, 3))
        a_ff = np.zeros((n, 3))
        out: StepOutput | None = None
        events: list[dict[str, Any]] = []
        active = x.active
        g = self.guidance
        if x.phase in ("arming", "climb") or (x.phase == "dgf" and x.paused):
            anchor = np.asarray(x.hold_at if x.phase == "dgf" else x.anchor, dtype=float)
            if self._trim_anchor is None or not np.array_equal(anchor, self._trim_anchor):
                self._trim, self._trim_anchor = np.zeros((n, 2)), anchor.copy()  # a new hold
            flying = x.in_flight & active
            self._trim[flying] = g.hold_trim(self._trim[flying], q_pred[flying, :2], anchor[flying])
            v_sp[:, :2] = g.hold_xy(q_pred[:, :2], anchor, self._trim)
            v_sp[:, 2] = g.vertical(alt_pred)
            if x.phase == "arming":
                v_sp[~x.in_flight] = 0.0  # zero setpoints until armed (PX4 wants the stream first)
        elif x.phase == "dgf":
            self._trim_anchor = None
            qh = np.where(active[:, None], q_pred[:, :2], x.ned[:, :2])
            ph = np.where(active[:, None], v_pred[:, :2], 0.0)
            out = self.controller.step(qh, ph, x.t_game, active)
            v_sp[:, :2], a_ff[:, :2] = g.from_accel(ph, out.u)
            v_sp[:, 2] = g.vertical(alt_pred)
        if self.envelope is not None and x.phase in ("climb", "dgf"):
            env = self.envelope.apply(q_pred[:, :2], alt_pred, v_sp, a_ff, active & x.in_flight,
                                      dgf=x.phase == "dgf")
            v_sp, a_ff = env.v_sp, env.a_ff
            events.extend(env.events)
        v_sp[~active] = 0.0
        a_ff[~active] = 0.0
        return CycleResult(v_sp=v_sp, a_ff=a_ff, q_pred=q_pred, v_pred=v_pred, out=out, events=events)

    def sent(self, t_effect: float, result: CycleResult) -> None:
        """Tell the predictor what was commanded (also when nothing was sent: it is what the
        vehicles would have been told, and the stall path then stops every stream anyway)."""
        self.predictor.commanded(t_effect, result.v_sp, result.a_ff)
