"""Real PX4 and ArduCopter SITL swarms: find the builds, place and start the instances, stop them.

Used by ``dgf-mav sitl`` (a launcher that runs until Ctrl-C) and by ``dgf-mav fly --px4 DIR
/ --ardupilot DIR`` (which starts a swarm for one flight, the way it starts the mock).
"""
from dgf_mav.sitl.builds import AUTOPILOTS, ENV_VARS, Build, find_build
from dgf_mav.sitl.instance import BASE_PORT, Home, Instance
from dgf_mav.sitl.plan import SwarmPlan, homes_for, parse_autopilots, plan_swarm
from dgf_mav.sitl.swarm import SitlError, SitlSwarm

__all__ = ["AUTOPILOTS", "BASE_PORT", "ENV_VARS", "Build", "Home", "Instance", "SitlError", "SitlSwarm",
           "SwarmPlan", "find_build", "homes_for", "parse_autopilots", "plan_swarm"]
