"""Mock PX4 (default) or ArduCopter autopilot swarm on MAVLink 2 over UDP, for tests and
demos without SITL.

It stands alone: it needs only pymavlink, numpy, pymap3d and PyYAML, speaks MAVLink through
pymavlink's own parser and signing, and takes its spawn points as data (``--positions``).
Each vehicle has PX4 SITL's two links: offboard (``local_port_base + i`` to ``base_port + i``)
and, when asked, a ground-station link (``gcs_local_port_base + i`` to ``gcs_port``).

Public surface: :class:`MockSwarm` (run N vehicles in-process; ``autopilot="ardupilot"`` or a
per-vehicle list picks the firmware), :class:`BootTiming`, :class:`VehicleState`,
:class:`Signing`; the ``mock-autopilot`` console script wraps the same class.
"""
from mock_autopilot.autopilot import BootTiming, Vehicle
from mock_autopilot.swarm import MockSwarm, VehicleState
from mock_autopilot.wire import Signing

__all__ = ["BootTiming", "MockSwarm", "Signing", "Vehicle", "VehicleState"]
