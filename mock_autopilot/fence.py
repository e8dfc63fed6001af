"""The geofence upload as PX4 and ArduCopter take it: the MAVLink mission protocol with
``mission_type = MAV_MISSION_TYPE_FENCE``.

The ground sends MISSION_COUNT; the vehicle asks for each item in turn (MISSION_REQUEST_INT
with the same mission type), and when the last one has come it answers MISSION_ACK
(MAV_MISSION_ACCEPTED, or the reason it refuses). An item out of order is asked for again,
a new MISSION_COUNT restarts the transfer. Polygon vertices (MAV_CMD_NAV_FENCE_POLYGON_
VERTEX_INCLUSION/EXCLUSION) carry the polygon's vertex count in param1; a polygon whose
count disagrees, or with fewer than three vertices, is refused (MAV_MISSION_INVALID_PARAM1),
as PX4's geofence loader does. The accepted fence replaces the old one.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as M

__all__ = ["FenceStore", "FENCE"]

FENCE = M.MAV_MISSION_TYPE_FENCE
_VERTICES = (M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
_SUPPORTED = (*_VERTICES, M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
              M.MAV_CMD_NAV_FENCE_RETURN_POINT)
MAX_ITEMS = 256


@dataclass
class FenceStore:
    """One vehicle's fence: the accepted items, and a transfer in progress."""

    items: list[M.MAVLink_mission_item_int_message] = field(default_factory=list)
    uploads: int = 0
    _incoming: list[M.MAVLink_mission_item_int_message | None] = field(default_factory=list)

    @property
    def polygons(self) -> list[list[tuple[float, float]]]:
        """Inclusion polygons as (lat, lon) degrees."""
        out, current = [], []
        for it in self.items:
            if it.command == M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION:
                current.append((it.x / 1e7, it.y / 1e7))
                if len(current) == int(it.param1):
                    out.append(current)
                    current = []
        return out

    def on_count(self, msg: M.MAVLink_message, sysid: int, compid: int) -> list[M.MAVLink_message]:
        if getattr(msg, "mission_type", 0) != FENCE:
            return []  # missions and rally points are not the mock's business
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if msg.count > MAX_ITEMS:
            return [self._ack(src, M.MAV_MISSION_NO_SPACE)]
        self._incoming = [None] * msg.count
        if msg.count == 0:
            self.items = []
            return [self._ack(src, M.MAV_MISSION_ACCEPTED)]
        return [self._request(src, 0)]

    def on_item(self, msg: M.MAVLink_message) -> list[M.MAVLink_message]:
        if getattr(msg, "mission_type", 0) != FENCE or not self._incoming:
            return []
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        expected = next(i for i, it in enumerate(self._incoming) if it is None)
        if msg.seq != expected:
            return [self._request(src, expected)]
        if msg.command not in _SUPPORTED:
            self._incoming = []
            return [self._ack(src, M.MAV_MISSION_UNSUPPORTED)]
        self._incoming[msg.seq] = msg
        if msg.seq + 1 < len(self._incoming):
            return [self._request(src, msg.seq + 1)]
        items, self._incoming = list(self._incoming), []
        result = _check(items)
        if result == M.MAV_MISSION_ACCEPTED:
            self.items = items
            self.uploads += 1
        return [self._ack(src, result)]

    @staticmethod
    def _request(src: tuple[int, int], seq: int) -> M.MAVLink_message:
        return M.MAVLink_mission_request_int_message(src[0], src[1], seq, FENCE)

    @staticmethod
    def _ack(src: tuple[int, int], result: int) -> M.MAVLink_message:
        return M.MAVLink_mission_ack_message(src[0], src[1], result, FENCE)


def _check(items: list) -> int:
    """Polygons must be whole: ``param1`` vertices in a row, each saying the same count (>= 3)."""
    i = 0
    while i < len(items):
        it = items[i]
        if it.command in _VERTICES:
            count = int(it.param1)
            group = items[i:i + count]
            if count < 3 or len(group) < count or any(g.command != it.command or int(g.param1) != count
                                                       for g in group):
                return M.MAV_MISSION_INVALID_PARAM1
            i += count
        else:
            i += 1
    return M.MAV_MISSION_ACCEPTED
