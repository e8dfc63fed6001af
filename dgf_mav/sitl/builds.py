"""Find a PX4 or ArduCopter SITL build in a folder the user names.

Two layouts are accepted for each autopilot, because users arrive with either: the small
release-style archive (``px4/bin/px4`` + ``px4/etc``; ``ardupilot/bin/arducopter`` +
``ardupilot/copter.parm``) and a source checkout after its own build (PX4
``build/px4_sitl_default/{bin/px4,etc}``; ArduPilot ``build/sitl/bin/arducopter`` +
``Tools/autotest/default_params/copter.parm``). The folder may be the archive's top folder,
the one that contains it, or the checkout. Anything missing or not executable is one
:class:`~dgf_mav.errors.InputError` line naming what was looked for, so a typo in ``--px4``
never turns into a cryptic failure of a child process later.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from dgf_mav.errors import InputError

__all__ = ["AUTOPILOTS", "ENV_VARS", "Build", "find_build"]

AUTOPILOTS = ("px4", "ardupilot")
ENV_VARS = {"px4": "DGF_PX4_SITL", "ardupilot": "DGF_ARDUPILOT_SITL"}

# (binary, data) relative to the folder given, in the order tried.
_LAYOUTS: dict[str, tuple[tuple[str, str], ...]] = {
    "px4": (
        ("px4/bin/px4", "px4/etc"),
        ("bin/px4", "etc"),
        ("build/px4_sitl_default/bin/px4", "build/px4_sitl_default/etc"),
    ),
    "ardupilot": (
        ("ardupilot/bin/arducopter", "ardupilot/copter.parm"),
        ("bin/arducopter", "copter.parm"),
        ("build/sitl/bin/arducopter", "Tools/autotest/default_params/copter.parm"),
    ),
}


@dataclass(frozen=True)
class Build:
    """A usable SITL build: the binary and its data (PX4's ``etc`` folder, ArduCopter's
    default parameter file)."""

    autopilot: str
    binary: Path
    data: Path


def find_build(autopilot: str, folder: str | Path) -> Build:
    """The build of ``autopilot`` in ``folder``; :class:`InputError` (exit 2) if there is none."""
    if autopilot not in _LAYOUTS:
        raise InputError(f"unknown autopilot {autopilot!r}: use one of {', '.join(AUTOPILOTS)}")
    root = Path(folder).expanduser()
    if not root.is_dir():
        raise InputError(f"{autopilot} SITL folder {root} does not exist")
    for binary_rel, data_rel in _LAYOUTS[autopilot]:
        binary = root / binary_rel
        if not binary.exists():
            continue
        if not binary.is_file() or not os.access(binary, os.X_OK):
            raise InputError(f"{binary} is not an executable file")
        data = root / data_rel
        if not data.exists():
            raise InputError(f"{binary} found but not {data} beside it")
        return Build(autopilot, binary.resolve(), data.resolve())
    tried = ", ".join(b for b, _ in _LAYOUTS[autopilot])
    raise InputError(f"no {autopilot} SITL build in {root} (looked for {tried})")
