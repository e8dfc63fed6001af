"""Pieces of the ground controller (:mod:`dgf_mav.flight.flight`): scheduling, guidance, terminal status.

Each module has one job and none touches sockets: the flight wires them to link sessions.
"""
