"""PX4 flight modes as they appear on the wire (px4_custom_mode.h).

PX4 packs its mode into HEARTBEAT.custom_mode as ``main_mode << 16 | sub_mode << 24``; ground
stations and MAVSDK decode exactly this, so the mock must produce the same integers.
"""
from __future__ import annotations

from enum import IntEnum


class Main(IntEnum):
    MANUAL = 1
    ALTCTL = 2
    POSCTL = 3
    AUTO = 4
    ACRO = 5
    OFFBOARD = 6
    STABILIZED = 7


class AutoSub(IntEnum):
    READY = 1
    TAKEOFF = 2
    LOITER = 3
    MISSION = 4
    RTL = 5
    LAND = 6
    FOLLOW_TARGET = 8
    PRECLAND = 9


def custom_mode(main: int, sub: int = 0) -> int:
    return (int(main) << 16) | (int(sub) << 24)


def split_custom_mode(value: int) -> tuple[int, int]:
    return (value >> 16) & 0xFF, (value >> 24) & 0xFF


LOITER = custom_mode(Main.AUTO, AutoSub.LOITER)  # 0x03040000, boot mode
TAKEOFF = custom_mode(Main.AUTO, AutoSub.TAKEOFF)
LAND = custom_mode(Main.AUTO, AutoSub.LAND)
RTL = custom_mode(Main.AUTO, AutoSub.RTL)
OFFBOARD = custom_mode(Main.OFFBOARD)
POSCTL = custom_mode(Main.POSCTL)

NAMES = {
    LOITER: "AUTO.LOITER",
    TAKEOFF: "AUTO.TAKEOFF",
    LAND: "AUTO.LAND",
    RTL: "AUTO.RTL",
    OFFBOARD: "OFFBOARD",
    POSCTL: "POSCTL",
}


def mode_name(value: int) -> str:
    return NAMES.get(value, f"0x{value:08x}")
