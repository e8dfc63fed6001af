"""Headless runs of the core: one mission (:mod:`runner`) or a grid of them in parallel (:mod:`sweep`)."""
from dgf_mav.sim.runner import run_sim

__all__ = ["run_sim"]
