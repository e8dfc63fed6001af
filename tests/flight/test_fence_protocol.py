"""The mock takes a fence the way PX4/ArduCopter do (mission protocol, mission_type FENCE):
items asked for in order, a broken polygon refused, a new count restarting the transfer."""
from pymavlink.dialects.v20 import common as M

from mock_autopilot.fence import FenceStore


class _Msg:
    def __init__(self, msg, src=(255, 190)) -> None:
        self.msg = msg
        self.src = src

    def __getattr__(self, name):
        return getattr(self.msg, name)

    def get_srcSystem(self):
        return self.src[0]

    def get_srcComponent(self):
        return self.src[1]


def _item(seq: int, count: int, lat: float, lon: float, command=M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION):
    return _Msg(M.MAVLink_mission_item_int_message(1, 1, seq, M.MAV_FRAME_GLOBAL, command, 0, 0, float(count), 0, 0, 0,
                                                   int(lat * 1e7), int(lon * 1e7), 0, M.MAV_MISSION_TYPE_FENCE))


def test_polygon_upload_is_requested_item_by_item_and_accepted() -> None:
    store = FenceStore()
    pts = [(47.0, 8.0), (47.001, 8.0), (47.001, 8.001), (47.0, 8.001)]
    out = store.on_count(_Msg(M.MAVLink_mission_count_message(1, 1, 4, M.MAV_MISSION_TYPE_FENCE)), 1, 1)
    for seq, (lat, lon) in enumerate(pts):
        assert out[0].get_msgId() == M.MAVLINK_MSG_ID_MISSION_REQUEST_INT and out[0].seq == seq
        assert out[0].mission_type == M.MAV_MISSION_TYPE_FENCE
        out = store.on_item(_item(seq, 4, lat, lon))
    assert out[0].get_msgId() == M.MAVLINK_MSG_ID_MISSION_ACK and out[0].type == M.MAV_MISSION_ACCEPTED
    assert store.polygons == [pts]


def test_out_of_order_item_is_asked_again_and_a_short_polygon_is_refused() -> None:
    store = FenceStore()
    store.on_count(_Msg(M.MAVLink_mission_count_message(1, 1, 2, M.MAV_MISSION_TYPE_FENCE)), 1, 1)
    again = store.on_item(_item(1, 2, 47.0, 8.0))
    assert again[0].seq == 0
    store.on_item(_item(0, 2, 47.0, 8.0))
    ack = store.on_item(_item(1, 2, 47.001, 8.0))
    assert ack[0].type == M.MAV_MISSION_INVALID_PARAM1 and store.polygons == []
    # a mission (not a fence) is not the mock's business
    assert store.on_count(_Msg(M.MAVLink_mission_count_message(1, 1, 2, M.MAV_MISSION_TYPE_MISSION)), 1, 1) == []
