"""Fly a script on the mock's physics directly: a deterministic record, no sockets, no clock.

Why: the plain tests that hold the mock to the stored profiles must not depend on how busy
the machine is; the physics is stepped at its own rate with setpoints at the script rate,
exactly as the mock's autopilot would write them.
"""
from __future__ import annotations

import numpy as np

from dgf_mav.identify.record import Recorder, IdRecord
from dgf_mav.identify.script import Script
from mock_autopilot.physics import AXIS_VELOCITY, SwarmPhysics
from mock_autopilot.response import Response

__all__ = ["drive", "hovering"]


def hovering(response: Response, rate: float) -> SwarmPhysics:
    """One vehicle with ``response``, armed and hovering at 10 m, flown by velocity setpoints."""
    ph = SwarmPhysics(1, rate=rate)
    ph.set_response(0, response)
    ph.set_armed(0, True)
    ph.landed[0] = False
    ph.armed_at[0] = -10.0
    ph.pos[0] = (0.0, 0.0, -10.0)
    ph.axis_mode[0] = AXIS_VELOCITY
    return ph


def drive(script: Script, response: Response, *, rate: float = 200.0, sp_hz: float = 20.0,
          tel_hz: float = 50.0) -> IdRecord:
    ph = hovering(response, rate)
    rec = Recorder(1, response.name, [s.label for s in script.segments])
    dt = 1.0 / rate
    sp_every, tel_every = int(round(rate / sp_hz)), int(round(rate / tel_hz))
    v_prev = np.zeros(3)
    steps = int(script.duration * rate)
    for k in range(steps):
        t = k * dt
        if k % sp_every == 0:
            v, a, seg = script.setpoint(t, v_prev, ph.vel[0].copy(), 1.0 / sp_hz)
            v_prev = v
            ph.vel_sp[0], ph.acc_sp[0] = v, a
            rec.setpoint(t, v, a, seg)
        if k % tel_every == 0:
            rec.sample(t, ph.pos[0].copy(), ph.vel[0].copy())
        ph.step(dt)
    return rec.result()
