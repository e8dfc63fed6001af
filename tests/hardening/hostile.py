"""A hostile sender: junk, truncated, mutated and forged MAVLink datagrams at a set of UDP ports.

Run as a separate process (``python -m tests.hardening.hostile``) so that generating and
sending tens of thousands of datagrams competes with the flight for a core the way a real
attacker on the network would, not for the flight's own event loop. Prints one JSON line of
what it sent, by kind.

Kinds: ``junk`` random bytes · ``truncated`` a valid frame cut short · ``mutated`` a valid
frame with bytes flipped · ``foreign`` well-formed frames from other system ids · ``forged_ack``
COMMAND_ACKs in the vehicle's name for commands nobody sent · ``absurd`` LOCAL_POSITION_NED in
the vehicle's name with NaN, 1e9 m or 1e3 m/s · ``time_jump`` plausible positions with
time_boot_ms far in the future or near zero · ``bad_origin`` GPS_GLOBAL_ORIGIN elsewhere on Earth.
"""
from __future__ import annotations

import argparse
import json
import math
import random
import socket
import sys
import time
from collections import Counter

from pymavlink.dialects.v20 import common as mavlink

from dgf_mav.link.codec import MavCodec

M = mavlink
KINDS = ("junk", "truncated", "mutated", "foreign", "forged_ack", "absurd", "time_jump", "bad_origin")
_FORGED_COMMANDS = (M.MAV_CMD_NAV_LAND, M.MAV_CMD_NAV_RETURN_TO_LAUNCH, M.MAV_CMD_REQUEST_MESSAGE,
                    M.MAV_CMD_DO_REPOSITION, M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN)


def _codec(sysid: int, compid: int = 1) -> MavCodec:
    return MavCodec(sysid=sysid, compid=compid)


def make_datagram(kind: str, vehicle_sysid: int, rng: random.Random) -> bytes:
    me = _codec(vehicle_sysid)
    mav = me.mav
    if kind == "junk":
        return rng.randbytes(rng.randint(1, 300))
    if kind in ("truncated", "mutated"):
        frame = me.encode(mav.local_position_ned_encode(rng.randint(0, 2**31), 1.0, 2.0, -10.0, 0.5, 0.0, 0.0))
        if kind == "truncated":
            return frame[: rng.randint(1, len(frame) - 1)]
        data = bytearray(frame)
        for _ in range(rng.randint(1, 3)):
            data[rng.randrange(len(data))] = rng.randrange(256)
        return bytes(data)
    if kind == "foreign":
        other = _codec(rng.choice([s for s in range(2, 250) if s != vehicle_sysid]))
        if rng.random() < 0.5:
            return other.encode(other.mav.heartbeat_encode(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, 0, 0, 0))
        return other.encode(other.mav.local_position_ned_encode(rng.randint(0, 2**31), 5e3, 5e3, -10.0, 0, 0, 0))
    if kind == "forged_ack":
        return me.encode(mav.command_ack_encode(rng.choice(_FORGED_COMMANDS), rng.randrange(6), 0, 0, 255, 190))
    if kind == "absurd":
        bad = rng.choice([math.nan, math.inf, -math.inf, 1e9, -1e9])
        t = rng.randint(0, 2**31)
        if rng.random() < 0.5:
            return me.encode(mav.local_position_ned_encode(t, bad, 0.0, -10.0, 0.0, 0.0, 0.0))
        return me.encode(mav.local_position_ned_encode(t, 0.0, 0.0, -10.0, rng.choice([1e3, -5e2, math.nan]), 0, 0))
    if kind == "time_jump":
        t = rng.randint(100_000_000, 4_000_000_000) if rng.random() < 0.5 else rng.randint(0, 500)
        return me.encode(mav.local_position_ned_encode(t, 0.0, 0.0, -10.0, 0.0, 0.0, 0.0))
    if kind == "bad_origin":
        return me.encode(mav.gps_global_origin_encode(int(rng.uniform(-80, 80) * 1e7), int(rng.uniform(-170, 170) * 1e7),
                                                      rng.randint(-1000, 100000) * 1000))
    raise ValueError(kind)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="hostile")
    p.add_argument("--ports", required=True, help="comma-separated UDP ports on 127.0.0.1")
    p.add_argument("--sysids", required=True, help="the vehicle sysid behind each port, comma-separated")
    p.add_argument("--count", type=int, default=30000)
    p.add_argument("--rate", type=float, default=2500.0, help="datagrams per second")
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args(argv)
    ports = [int(x) for x in args.ports.split(",")]
    sysids = [int(x) for x in args.sysids.split(",")]
    rng = random.Random(args.seed)
    plan = []
    for _ in range(args.count):
        k = rng.randrange(len(ports))
        kind = rng.choice(KINDS)
        plan.append((kind, ports[k], make_datagram(kind, sysids[k], rng)))
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sent: Counter[str] = Counter()
    start = time.monotonic()
    for n, (kind, port, data) in enumerate(plan):
        due = start + n / args.rate
        delay = due - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        try:
            sock.sendto(data, ("127.0.0.1", port))
            sent[kind] += 1
        except OSError:
            sent["send_error"] += 1
    # Anything sent back to us would mean the controller answered the attacker.
    sock.setblocking(False)
    replies = 0
    try:
        while True:
            sock.recv(65536)
            replies += 1
    except (BlockingIOError, OSError):
        pass
    print(json.dumps({"sent": dict(sent), "total": sum(sent.values()), "replies": replies,
                      "seconds": round(time.monotonic() - start, 2)}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
