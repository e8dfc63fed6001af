"""Missions: a YAML file in, a validated immutable :class:`Mission` out (:mod:`schema`), and the one
place that turns a mission into core objects (:mod:`scenario`)."""
from dgf_mav.mission.schema import Mission, check_geometry, load_mission, parse_mission

__all__ = ["Mission", "check_geometry", "load_mission", "parse_mission"]
