"""dgf-mav: Dual-Game Flocking for MAVLink multicopter swarms.

The public surface is small on purpose: missions in, flights and records out. The algorithm
lives in :mod:`dgf_mav.core` (pure numpy), drivers around it (sim, ground) never reach into
each other.
"""
from dgf_mav.errors import DgfMavError, LinkError, MissionError

__all__ = ["DgfMavError", "LinkError", "MissionError", "__version__"]
__version__ = "0.1.0"
