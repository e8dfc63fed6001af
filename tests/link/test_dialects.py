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
