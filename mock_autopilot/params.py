"""The handful of PX4 parameters the mock honours, and their wire encoding.

PX4 advertises MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE: an INT32 parameter travels as
its four bytes reinterpreted as the float ``param_value`` (not converted). MAVSDK and QGC
decode it that way, so PARAM_VALUE and PARAM_SET must do the same.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

FLOAT = mavlink.MAV_PARAM_TYPE_REAL32
INT32 = mavlink.MAV_PARAM_TYPE_INT32

# name: (type, default). Defaults are PX4's (main, 2025).
DEFAULTS: dict[str, tuple[int, float | int]] = {
    "COM_OF_LOSS_T": (FLOAT, 1.0),
    "COM_OBL_RC_ACT": (INT32, 0),
    "COM_DISARM_LAND": (FLOAT, 2.0),
    "COM_DISARM_PRFLT": (FLOAT, 10.0),
    "COM_RC_IN_MODE": (INT32, 3),
    "MPC_XY_VEL_MAX": (FLOAT, 12.0),
    "MPC_ACC_HOR_MAX": (FLOAT, 5.0),
    "MPC_ACC_HOR": (FLOAT, 3.0),
    "MPC_Z_VEL_MAX_UP": (FLOAT, 3.0),
    "MPC_Z_VEL_MAX_DN": (FLOAT, 1.5),
    "MPC_LAND_SPEED": (FLOAT, 0.7),
    "MPC_TKO_SPEED": (FLOAT, 1.5),
    "MIS_TAKEOFF_ALT": (FLOAT, 2.5),
    "RTL_RETURN_ALT": (FLOAT, 30.0),
    "NAV_DLL_ACT": (INT32, 0),
    "MAV_SYS_ID": (INT32, 1),
    "MAV_TYPE": (INT32, 2),
    "SYS_AUTOSTART": (INT32, 10040),
}


def encode_value(ptype: int, value: float | int) -> float:
    """The float that goes into PARAM_VALUE.param_value for this parameter."""
    if ptype == INT32:
        return struct.unpack("<f", struct.pack("<i", int(value)))[0]
    return float(value)


def decode_value(ptype: int, wire: float) -> float | int:
    if ptype == INT32:
        return struct.unpack("<i", struct.pack("<f", wire))[0]
    return float(wire)


@dataclass
class ParamStore:
    """Per-vehicle values; survives a reboot like PX4's parameter file.

    ``table`` is the firmware's parameter list (PX4's by default; ArduCopter brings its own).
    """

    values: dict[str, float | int]
    table: dict[str, tuple[int, float | int]] = field(default_factory=lambda: DEFAULTS)

    @classmethod
    def defaults(cls, *, sysid: int, table: dict[str, tuple[int, float | int]] | None = None,
                 sysid_param: str = "MAV_SYS_ID") -> "ParamStore":
        table = DEFAULTS if table is None else table
        values = {name: default for name, (_t, default) in table.items()}
        values[sysid_param] = sysid
        return cls(values, table)

    def __getitem__(self, name: str) -> float | int:
        return self.values[name]

    def names(self) -> list[str]:
        return list(self.table)

    def message(self, name: str) -> mavlink.MAVLink_param_value_message:
        ptype = self.table[name][0]
        index = self.names().index(name)
        return mavlink.MAVLink_param_value_message(
            name.encode(), encode_value(ptype, self.values[name]), ptype, len(self.table), index
        )

    def set_from_wire(self, name: str, wire: float, wire_type: int) -> bool:
        """Apply a PARAM_SET; ``False`` if the name is unknown (PX4 then stays silent)."""
        if name not in self.table:
            return False
        ptype = self.table[name][0]
        # Bytewise is PX4's encoding, but pymavlink-based tools often send the plain float
        # cast (5 -> 5.0). Small bytewise integers are denormal floats, never integral and
        # non-zero, so an integral non-zero float can only be a cast.
        if ptype == INT32 and wire != 0.0 and float(wire).is_integer():
            value: float | int = int(wire)
        else:
            value = decode_value(ptype, wire)
        del wire_type  # PX4 keeps its own type for a known parameter
        self.values[name] = value
        return True
