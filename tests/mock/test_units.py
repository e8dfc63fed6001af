"""Socket-free checks of the physics envelope, setpoint parsing and fault injection."""
from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from mock_autopilot import setpoints
from mock_autopilot.faults import FaultInjector
from mock_autopilot.physics import AXIS_ACCEL, AXIS_POSITION, AXIS_VELOCITY, SwarmPhysics


def _fly(ph: SwarmPhysics, seconds: float, dt: float = 0.005) -> None:
    for _ in range(int(seconds / dt)):
        ph.step(dt)


def test_envelope_speed_accel_and_climb_limits():
    ph = SwarmPhysics(2)
    ph.set_armed(0, True)
    ph.set_armed(1, True)
    ph.axis_mode[:] = AXIS_VELOCITY
    ph.vel_sp[0] = (30.0, 0.0, -10.0)  # beyond MPC_XY_VEL_MAX and MPC_Z_VEL_MAX_UP
    ph.vel_sp[1] = (0.0, 0.0, -1.0)
    _fly(ph, 1.0)  # spool-up: nothing moves during the first second after arming
    assert np.allclose(ph.pos, 0.0) and ph.landed.all()
    _fly(ph, 0.5)
    speed_after = np.hypot(*ph.vel[0, :2])
    assert speed_after <= 5.0 * 0.5 + 1e-6, "MPC_ACC_HOR_MAX bounds the acceleration"
    _fly(ph, 10.0)
    assert np.hypot(*ph.vel[0, :2]) == pytest.approx(12.0, abs=0.01)
    assert ph.vel[0, 2] == pytest.approx(-3.0, abs=0.01)
    assert not ph.landed[0]
    # Descend limit and landing.
    ph.vel_sp[1] = (0.0, 0.0, 5.0)
    _fly(ph, 0.5)
    assert ph.vel[1, 2] <= 1.5 + 1e-6
    _fly(ph, 15.0)
    assert ph.pos[1, 2] == 0.0 and ph.landed[1]


def test_disarmed_in_air_falls_and_position_mode_converges():
    ph = SwarmPhysics(1)
    ph.set_armed(0, True)
    _fly(ph, 1.0)
    ph.axis_mode[0] = AXIS_POSITION
    ph.pos_sp[0] = (5.0, -3.0, -4.0)
    _fly(ph, 15.0)
    assert np.allclose(ph.pos[0], (5.0, -3.0, -4.0), atol=0.05)
    ph.set_armed(0, False)
    _fly(ph, 2.0)
    assert ph.pos[0, 2] == 0.0


def _sp(mask: int, frame: int = mavlink.MAV_FRAME_LOCAL_NED, **kw) -> mavlink.MAVLink_message:
    f = dict(x=0.0, y=0.0, z=0.0, vx=0.0, vy=0.0, vz=0.0, afx=0.0, afy=0.0, afz=0.0, yaw=0.0, yaw_rate=0.0)
    f.update(kw)
    return mavlink.MAVLink_set_position_target_local_ned_message(0, 1, 1, frame, mask, **f)


def test_setpoint_type_masks_and_frames():
    ph = SwarmPhysics(1)
    ph.pos[0] = (10.0, 0.0, -5.0)
    ph.yaw[0] = np.pi / 2  # facing east
    vel = setpoints.parse(_sp(0x0DC7, vx=1.0, vy=2.0, vz=-0.5), ph, 0)
    assert vel.axis_mode == (AXIS_VELOCITY,) * 3 and vel.vel == (1.0, 2.0, -0.5)
    pos = setpoints.parse(_sp(0x0DF8, x=1.0, y=2.0, z=-3.0), ph, 0)
    assert pos.axis_mode == (AXIS_POSITION,) * 3 and pos.pos == (1.0, 2.0, -3.0)
    acc = setpoints.parse(_sp(0x0C3F, afx=1.0), ph, 0)
    assert acc.axis_mode == (AXIS_ACCEL,) * 3
    offset = setpoints.parse(_sp(0x0DF8, frame=mavlink.MAV_FRAME_LOCAL_OFFSET_NED, x=1.0), ph, 0)
    assert offset.pos == pytest.approx((11.0, 0.0, -5.0))
    body = setpoints.parse(_sp(0x0DC7, frame=mavlink.MAV_FRAME_BODY_NED, vx=1.0), ph, 0)
    assert body.vel == pytest.approx((0.0, 1.0, 0.0), abs=1e-9), "body forward = east when facing east"
    assert setpoints.parse(_sp(0x0FFF), ph, 0) is None
    assert setpoints.parse(_sp(0x0DC7, frame=mavlink.MAV_FRAME_GLOBAL), ph, 0) is None
    yaw_rate = setpoints.parse(_sp(0x05C7, yaw_rate=0.3), ph, 0)
    assert yaw_rate.yaw_rate == pytest.approx(0.3)


def test_fault_injector_loss_rate_and_jitter():
    faults = FaultInjector(loss=0.3, delay_ms=20, jitter_ms=10, seed=1)
    plans = [faults.plan() for _ in range(20000)]
    dropped = sum(p is None for p in plans)
    assert dropped / len(plans) == pytest.approx(0.3, abs=0.02)
    delays = [p for p in plans if p is not None]
    assert 0.010 <= min(delays) and max(delays) <= 0.030
    assert np.std(delays) > 0.004, "jitter varies delays, so datagrams can be reordered"
    with pytest.raises(ValueError):
        FaultInjector(loss=2.0)
