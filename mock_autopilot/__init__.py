"""Mock PX4 (default) or ArduCopter autopilot swarm on MAVLink 2 over UDP, for tests and
demos without SITL.

Public surface: :class:`MockSwarm` (run N vehicles in-process; ``autopilot="ardupilot"`` or a
per-vehicle list picks the firmware), :class:`BootTiming`, :class:`VehicleState`; the
``mock-autopilot`` console script wraps the same class.
"""
from mock_autopilot.autopilot import BootTiming, Vehicle
from mock_autopilot.swarm import MockSwarm, VehicleState

__all__ = ["BootTiming", "MockSwarm", "Vehicle", "VehicleState"]
