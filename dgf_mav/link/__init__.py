"""MAVLink plumbing: URLs, the sans-I/O codec, transports, per-vehicle sessions, frames.

Encoding and decoding live in :mod:`dgf_mav.link.codec` and never touch a socket, so the
mock autopilot, the ground controller and the tests share one tested piece.
"""
