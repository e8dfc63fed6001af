"""What a booting vehicle says about itself, for the ready wait: EKF flags, GPS fix, PreArm texts.

Why a module of its own: real autopilots become flyable in stages (PX4 SIH in ~5 s, a cold
ArduCopter in 30-45 s: EKF initialised, tilt and yaw aligned, GPS detected, origin set,
"EKF3 IMU0 is using GPS"), and the operator needs to see which stage each vehicle is at, while
the ready wait needs to tell a vehicle that is still getting there from one that is stuck.
ArduPilot's EKF_STATUS_REPORT (ardupilotmega dialect) is not in the common dialect the codec
decodes, so its one message class is registered here (additive: nothing else changes).
"""
from __future__ import annotations

from collections import deque

from pymavlink.dialects.v20 import ardupilotmega as _apm
from pymavlink.dialects.v20 import common as mavlink

__all__ = ["BootState", "EKF_CONST_POS_MODE", "EKF_POS_HORIZ_ABS", "EKF_STATUS_REPORT"]

EKF_STATUS_REPORT = _apm.MAVLINK_MSG_ID_EKF_STATUS_REPORT
mavlink.mavlink_map.setdefault(EKF_STATUS_REPORT, _apm.MAVLink_ekf_status_report_message)
# What ArduCopter needs to take off in GUIDED and arm (Copter::ekf_has_absolute_position):
# an absolute horizontal position, not the constant-position fallback used before GPS is fused.
EKF_POS_HORIZ_ABS = _apm.EKF_POS_HORIZ_ABS
EKF_CONST_POS_MODE = _apm.EKF_CONST_POS_MODE
EKF_ATTITUDE = _apm.EKF_ATTITUDE
MAX_TEXTS = 256


class BootState:
    def __init__(self) -> None:
        self.statustext: deque[str] = deque(maxlen=8)
        self.ekf_flags: int | None = None  # None: the vehicle never sent EKF_STATUS_REPORT
        self.gps_fix: int | None = None  # GPS_RAW_INT.fix_type
        self.gps_sats = 0
        self.prearm_text: str | None = None  # last "PreArm: ..." / "Arm: ..." STATUSTEXT
        self.texts_seen: set[str] = set()  # distinct STATUSTEXTs: a new one is boot progress

    def on_gps_raw(self, msg) -> None:
        self.gps_fix, self.gps_sats = int(msg.fix_type), int(msg.satellites_visible)

    def on_ekf_status(self, msg) -> None:
        self.ekf_flags = int(msg.flags)

    def on_text(self, text: str) -> None:
        self.statustext.append(text)
        if len(self.texts_seen) < MAX_TEXTS:  # a vehicle cycling texts must not grow this without bound
            self.texts_seen.add(text)
        if text.lower().startswith(("prearm", "arm:")):  # periodic "PreArm: ..." or a refused arming's "Arm: ..."
            self.prearm_text = text

    @property
    def estimator_ok(self) -> bool | None:
        """``None`` when there is no EKF_STATUS_REPORT to judge by (PX4, older firmware, the mock)."""
        if self.ekf_flags is None:
            return None
        return bool(self.ekf_flags & EKF_POS_HORIZ_ABS) and not self.ekf_flags & EKF_CONST_POS_MODE

    def estimator_detail(self) -> str:
        parts = []
        if self.gps_fix is not None:
            parts.append(f"GPS fix {self.gps_fix}, {self.gps_sats} sats" if self.gps_fix >= 2 else "GPS no fix")
        if self.estimator_ok is False:
            parts.append("EKF not using GPS yet" if self.ekf_flags & EKF_ATTITUDE else "EKF aligning")
        return ", ".join(parts)

    def detail(self, item: str) -> str:
        """What the vehicle says about one item of :meth:`VehicleSession.missing`."""
        if item in ("position", "origin", "estimator"):
            return self.estimator_detail()
        if item == "pre-arm checks" and self.prearm_text:
            return self.prearm_text
        return ""

    def key(self) -> tuple:
        return (self.ekf_flags, self.gps_fix, len(self.texts_seen))
