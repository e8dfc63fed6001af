import pytest
from dgf_mav.link.dialects import Mode, TYPE_MASK_VEL_ACCEL, ardupilot, dialect_for, px4


def test_px4_modes_round_trip_through_custom_mode() -> None:
    d = px4()
    assert d.set_mode_params(Mode.OFFBOARD) == (1.0, 6.0, 0.0)
    assert d.set_mode_params(Mode.HOLD) == (1.0, 4.0, 3.0)
    assert d.set_mode_params(Mode.LAND) == (1.0, 4.0, 6.0)
    assert d.mode_of(0x03040000) is Mode.HOLD  # PX4 boot mode AUTO.LOITER
    assert d.mode_of(6 << 16) is Mode.OFFBOARD
    assert d.mode_of(0x06040000) is Mode.LAND
    assert d.mode_of(7 << 16) is Mode.OTHER


def test_px4_stream_plan_keeps_position_fast_and_silences_the_rest() -> None:
    from pymavlink.dialects.v20 import common as m

    streams = px4(position_hz=50).streams
    assert streams[m.MAVLINK_MSG_ID_LOCAL_POSITION_NED] == 50
    assert streams[m.MAVLINK_MSG_ID_ATTITUDE] == 0 and streams[m.MAVLINK_MSG_ID_HIGHRES_IMU] == 0
    assert px4().type_mask == TYPE_MASK_VEL_ACCEL == 0x0C07


def test_ardupilot_is_picked_by_heartbeat_and_uses_guided() -> None:
    d = dialect_for(3)
    assert d.name == "ardupilot" and d.needs_takeoff_command
    assert d.set_mode_params(Mode.OFFBOARD) == (1.0, 4.0, 0.0)
    assert d.mode_of(4) is Mode.OFFBOARD and d.mode_of(9) is Mode.LAND
    assert ardupilot().streams  # ArduPilot streams nothing until asked
    assert dialect_for(12).name == "px4"
    with pytest.raises(ValueError, match="MAV_AUTOPILOT_GENERIC"):
        dialect_for(0)  # never sent PX4 mode numbers


def test_ardupilot_gets_velocity_only_led_by_the_acceleration_and_never_past_the_limit() -> None:
    import math

    from dgf_mav.link.dialects import TYPE_MASK_VEL

    d = ardupilot()
    mask, v, a = d.wire_setpoint((1.0, 0.0, -0.5), (2.0, 0.0, 0.0), max_speed=5.0)
    assert mask == TYPE_MASK_VEL == 0x0DC7 and a == (0.0, 0.0, 0.0)
    assert v == (1.0 + 2.0 * d.velocity_lead_s, 0.0, -0.5)
    # at the limit, accelerating further: the lead must not carry the target past it
    _, v, _ = d.wire_setpoint((3.0, 4.0, 0.0), (3.0, 0.0, 0.0), max_speed=5.0)
    assert math.hypot(v[0], v[1]) == 5.0 and v[0] > 3.0
    # braking is led too (that is what stops it in time)
    _, v, _ = d.wire_setpoint((4.0, 0.0, 0.0), (-3.0, 0.0, 0.0), max_speed=5.0)
    assert v[0] == 4.0 - 3.0 * d.velocity_lead_s
    # PX4 takes the acceleration as a feed-forward: passed through untouched
    assert px4().wire_setpoint((1.0, 2.0, 0.0), (0.5, 0.0, 0.0), 5.0) == (0x0C07, (1.0, 2.0, 0.0), (0.5, 0.0, 0.0))


async def test_setpoint_bytes_follow_the_vehicles_dialect() -> None:
    """Real MAVLink bytes out of a session locked onto an ArduCopter heartbeat."""
    import asyncio

    from pymavlink.dialects.v20 import common as m

    from dgf_mav.link.clock import ScaledClock
    from dgf_mav.link.codec import MavCodec
    from dgf_mav.link.frames import Geodetic, MissionFrame
    from dgf_mav.link.session import VehicleSession
    from dgf_mav.link.telemetry import TelemetryTable
    from dgf_mav.link.transport import MockTransport
    from dgf_mav.link.urls import Endpoint

    ep = Endpoint("udpin", "127.0.0.1", 14540)
    vehicle = MavCodec(sysid=3, compid=1)
    transport = MockTransport(lambda endpoint, data: None)
    s = VehicleSession(0, ep, transport=transport, table=TelemetryTable(1), clock=ScaledClock(),
                       frame=MissionFrame(Geodetic(47.0, 8.0, 400.0)))
    s.max_speed = 5.0
    await s.open()
    transport.deliver(ep, vehicle.encode(vehicle.mav.heartbeat_encode(
        m.MAV_TYPE_QUADROTOR, m.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, m.MAV_STATE_STANDBY)))
    await asyncio.sleep(0.01)
    s.send_setpoint((4.9, 0.0, 0.0), (3.0, 0.0, 0.0))
    (msg,) = MavCodec(sysid=0, compid=0).decode(transport.channels[ep].sent[-1])
    assert msg.type_mask == 0x0DC7 and (msg.target_system, msg.vx, msg.afx) == (3, 5.0, 0.0)
