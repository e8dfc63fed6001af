"""A scripted in-memory autopilot for session tests (the real mock lives in mock_autopilot)."""
from __future__ import annotations

from collections import Counter

from pymavlink.dialects.v20 import common as mavlink

from dgf_mav.link.codec import MavCodec
from dgf_mav.link.urls import Endpoint


class FakeVehicle:
    """Answers COMMAND_LONG from a per-command script of results (None = stay silent)."""

    def __init__(self, sysid: int = 1, script: dict[int, list[int | None]] | None = None) -> None:
        self.codec = MavCodec(sysid=sysid, compid=1)
        self.script = script or {}
        self.received: list = []
        self.commands: Counter[int] = Counter()
        self.confirmations: list[int] = []

    def __call__(self, endpoint: Endpoint, data: bytes) -> list[bytes]:
        out = []
        for msg in MavCodec(sysid=0, compid=0).decode(data):
            self.received.append(msg)
            if msg.get_type() == "COMMAND_LONG":
                self.commands[msg.command] += 1
                self.confirmations.append(msg.confirmation)
                results = self.script.get(msg.command, [mavlink.MAV_RESULT_ACCEPTED])
                result = results.pop(0) if len(results) > 1 else results[0]
                if result is not None:
                    out.append(self.ack(msg.command, result, msg.get_srcSystem(), msg.get_srcComponent()))
        return out

    def ack(self, command: int, result: int, target_system: int = 255, target_component: int = 190) -> bytes:
        return self.codec.encode(self.codec.mav.command_ack_encode(command, result, 0, 0, target_system, target_component))

    def heartbeat(self, custom_mode: int = 0x03040000, armed: bool = False) -> bytes:
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
        return self.codec.encode(self.codec.mav.heartbeat_encode(
            mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, base, custom_mode, mavlink.MAV_STATE_STANDBY))

    def local_position(self, t_ms: int, x: float, y: float, z: float, vx: float = 0, vy: float = 0, vz: float = 0) -> bytes:
        return self.codec.encode(self.codec.mav.local_position_ned_encode(t_ms, x, y, z, vx, vy, vz))
