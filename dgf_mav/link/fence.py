"""Uploading a geofence polygon to a vehicle so the autopilot itself enforces it.

MAVLink mission protocol with ``mission_type = MAV_MISSION_TYPE_FENCE`` (PX4's geofence and
ArduPilot 4.x's ``MissionItemProtocol_Fence`` both take it): MISSION_COUNT, then one
MISSION_ITEM_INT per MISSION_REQUEST_INT (or the older MISSION_REQUEST) the vehicle sends,
then its MISSION_ACK. Each vertex is MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION with the
vertex count in param1, latitude/longitude in degE7, frame MAV_FRAME_GLOBAL.

Why the vehicle should hold the fence too: the flight's own envelope only acts while the
flight runs. A controller that died, a link that broke, a failsafe that flies somewhere —
the autopilot's fence still stands. Silence is retried by restarting the transfer (the
vehicle may have missed the count); an ack other than ACCEPTED is final and returned.
"""
from __future__ import annotations

import asyncio
from collections.abc import Sequence
from typing import Any

from pymavlink.dialects.v20 import common as M

from dgf_mav.errors import LinkError

__all__ = ["FENCE", "upload_fence", "fence_result_name"]

FENCE = M.MAV_MISSION_TYPE_FENCE


def fence_result_name(result: int) -> str:
    entry = M.enums["MAV_MISSION_RESULT"].get(result)
    return entry.name if entry is not None else f"MAV_MISSION_RESULT {result}"


async def upload_fence(session: Any, polygon: Sequence[tuple[float, float]], *, timeout: float = 1.0,
                       attempts: int = 4) -> int:
    """Upload one inclusion polygon of (lat, lon) degrees; returns the vehicle's MISSION_ACK
    type (MAV_MISSION_ACCEPTED = 0). Raises :class:`LinkError` if the vehicle never answers."""
    if len(polygon) < 3:
        raise ValueError("a fence polygon needs at least three vertices")
    sysid, compid = session.target
    inbox: asyncio.Queue = asyncio.Queue()

    def on_msg(msg: Any, now: float) -> None:
        if getattr(msg, "mission_type", 0) == FENCE and msg.get_srcSystem() == sysid:
            inbox.put_nowait(msg)

    for msgid in (M.MAVLINK_MSG_ID_MISSION_REQUEST_INT, M.MAVLINK_MSG_ID_MISSION_REQUEST, M.MAVLINK_MSG_ID_MISSION_ACK):
        session.subscribe(msgid, on_msg)
    count = len(polygon)
    items = [M.MAVLink_mission_item_int_message(
        sysid, compid, seq, M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, 0, 0,
        float(count), 0.0, 0.0, 0.0, int(round(lat * 1e7)), int(round(lon * 1e7)), 0.0, FENCE)
        for seq, (lat, lon) in enumerate(polygon)]
    for _ in range(attempts):
        session.send(M.MAVLink_mission_count_message(sysid, compid, count, FENCE))
        while True:
            try:
                msg = await asyncio.wait_for(inbox.get(), timeout)
            except asyncio.TimeoutError:
                break  # silence: start the transfer again
            if msg.get_msgId() == M.MAVLINK_MSG_ID_MISSION_ACK:
                return int(msg.type)
            if 0 <= msg.seq < count:
                session.send(items[msg.seq])
    raise LinkError(f"{session.label}: no answer to the geofence upload (MISSION_COUNT, fence) "
                    f"after {attempts} tries")
