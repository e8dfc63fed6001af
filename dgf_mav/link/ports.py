"""Finding free UDP ports on loopback, for the embedded mock swarm, tests and benchmarks.

A block of consecutive ports matters because the PX4 SITL convention numbers vehicle links
consecutively (14540+i); a random base in 20000-60000 keeps parallel runs apart.
"""
from __future__ import annotations

import random
import socket

from dgf_mav.errors import LinkError


def free_udp_block(count: int, *, attempts: int = 100, host: str = "127.0.0.1") -> int:
    """First port of ``count`` consecutive UDP ports that are free right now."""
    rng = random.Random()
    for _ in range(attempts):
        base = rng.randrange(20000, 60000 - count)
        socks: list[socket.socket] = []
        try:
            for port in range(base, base + count):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind((host, port))
            return base
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise LinkError(f"no block of {count} free UDP ports on {host}")
