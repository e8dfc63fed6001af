"""The pure DGF core: numpy arrays in, accelerations and motion states out.

No asyncio, sockets, clocks, files or CLI here (docs/architecture.md): the simulator, the
ground controller and the benchmarks all drive this same code.
"""
from dgf_mav.core.dgf import Controller
from dgf_mav.core.flocking import FlockingParams
from dgf_mav.core.obstacles import Scene
from dgf_mav.core.params import MODES, GameParams, MotionState, StepOutput

__all__ = ["MODES", "Controller", "FlockingParams", "GameParams", "MotionState", "Scene", "StepOutput"]
