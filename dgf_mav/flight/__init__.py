"""Pieces of the ground controller (:mod:`dgf_mav.ground`): scheduling, guidance, terminal status.

Each module has one job and none touches sockets: the flight wires them to link sessions.
"""
