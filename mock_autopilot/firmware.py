"""Which autopilot firmware a mock vehicle impersonates: its rules, boot timing, default streams.

The swarm picks one :class:`Firmware` per vehicle, so a swarm may mix PX4 and ArduCopter; the
sockets, clock, physics and fault injection do not care which.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from mock_autopilot.ardupilot import ARDUCOPTER_BOOT, QUIET, ArduCopter
from mock_autopilot.autopilot import BootTiming, Vehicle


@dataclass(frozen=True)
class Firmware:
    name: str
    vehicle: type[Vehicle]
    boot: BootTiming  # used when the swarm is given none
    streams: dict[int, float] | None  # what it sends unasked; None = the swarm's profile (full/lean)
    gcs_streams: dict[int, float] | None = None  # the same on the GCS link; None = PX4's normal set


FIRMWARES: dict[str, Firmware] = {
    "px4": Firmware("px4", Vehicle, BootTiming(), None),
    "ardupilot": Firmware("ardupilot", ArduCopter, ARDUCOPTER_BOOT, QUIET, QUIET),
}


def firmwares_for(autopilot: str | Sequence[str], count: int) -> list[Firmware]:
    """One firmware per vehicle from a name or a list of ``count`` names."""
    names = [autopilot] * count if isinstance(autopilot, str) else list(autopilot)
    if len(names) != count:
        raise ValueError(f"autopilot needs 1 or {count} names, got {len(names)}")
    unknown = sorted({n for n in names if n not in FIRMWARES})
    if unknown:
        raise ValueError(f"unknown autopilot {', '.join(unknown)} (choose from {', '.join(FIRMWARES)})")
    return [FIRMWARES[n] for n in names]
