"""Junk on the wire, foreign sysids and MAVLink 2 signing: counted, dropped, still responsive."""
from __future__ import annotations

import asyncio
import random

import pytest
from pymavlink.dialects.v20 import common as mavlink

from dgf_mav.link.codec import MavCodec, SigningConfig
from mock_autopilot import MockSwarm
from tests.mock.conftest import FAST_BOOT

M = mavlink
KEY = "ab" * 32
OTHER_KEY = "cd" * 32


def _junk(rng: random.Random, valid: list[bytes]) -> bytes:
    kind = rng.randrange(5)
    if kind == 0:
        return rng.randbytes(rng.randrange(1, 300))
    frame = bytearray(rng.choice(valid))
    if kind == 1:  # truncated
        return bytes(frame[: rng.randrange(1, len(frame))])
    if kind == 2:  # flipped bytes (CRC failure, or a different msgid/length)
        for _ in range(rng.randrange(1, 4)):
            frame[rng.randrange(len(frame))] ^= 1 << rng.randrange(8)
        return bytes(frame)
    if kind == 3:  # unknown message id with a garbage payload
        return bytes([0xFD, 9, 0, 0, 0, 245, 190, 0xF0, 0xFF, 0x00]) + rng.randbytes(11)
    return bytes(frame) * rng.randrange(2, 4) + rng.randbytes(5)  # concatenated + tail


async def test_fuzzed_datagrams_are_counted_and_a_valid_command_still_acks(ports, client_factory):
    base, local = ports(1)
    async with MockSwarm(count=1, base_port=base, local_port_base=local, boot=FAST_BOOT) as swarm:
        c = await client_factory(base, vehicle_port=local)
        await c.wait("HEARTBEAT")
        enc = MavCodec(sysid=245, compid=190)
        valid = [
            enc.encode(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 4, 3, 0, 0, 0, 0)),
            enc.encode(M.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, 0x0DC7, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0)),
            enc.encode(M.MAVLink_param_request_read_message(1, 1, b"COM_OF_LOSS_T", -1)),
            enc.encode(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)),
        ]
        rng = random.Random(1234)
        sent = 0
        for batch in range(400):
            for _ in range(50):
                c.send_raw(_junk(rng, valid))
                sent += 1
            # Sender and mock share this event loop: let it drain the socket between bursts
            # (bounded, so a mock that stopped reading fails the count below instead of hanging).
            await asyncio.sleep(0.002)
            for _ in range(100):
                if swarm.stats(0)["rx_datagrams"] >= sent - 5:
                    break
                await asyncio.sleep(0.002)
        ack = await c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, timeout=15)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        stats = swarm.stats(0)
        assert stats["rx_datagrams"] > sent * 0.5
        assert stats.get("dropped_crc", 0) > 1000
        assert stats.get("dropped_unknown", 0) > 100
        assert stats["decoded"] > 0  # the intact frames inside the junk were still used
        assert swarm.vehicles[0].armed


async def test_signing_refuses_unsigned_and_wrong_key(ports, client_factory):
    base, local = ports(1)
    async with MockSwarm(count=1, base_port=base, local_port_base=local, boot=FAST_BOOT, signing=KEY) as swarm:
        good = await client_factory(base, vehicle_port=local, signing=SigningConfig.from_hex(KEY))
        hb = await good.wait("HEARTBEAT", timeout=10)
        assert hb.get_signed(), "a client with the key receives signed telemetry"
        await swarm.wait_for(lambda: swarm.vehicles[0].ready(swarm.sim_time), timeout=5, what="ready")
        # The same socket, different codecs: an unsigned and a wrongly signed ARM.
        unsigned = MavCodec(sysid=245, compid=190)
        wrong = MavCodec(sysid=245, compid=190, signing=SigningConfig.from_hex(OTHER_KEY))
        arm = M.MAVLink_command_long_message(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        sp = M.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, 0x0DC7, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0)
        for codec in (unsigned, wrong):
            good.send_raw(codec.encode(arm))
            good.send_raw(codec.encode(sp))
        await swarm.wait_for(lambda: swarm.stats(0).get("dropped_signature", 0) >= 4, timeout=5, what="refusals")
        await asyncio.sleep(0.3)
        assert not swarm.vehicles[0].armed
        assert swarm.stats(0).get("setpoints", 0) == 0
        assert not any(m.command == M.MAV_CMD_COMPONENT_ARM_DISARM for _t, m in good.messages["COMMAND_ACK"])
        ack = await good.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert ack.result == M.MAV_RESULT_ACCEPTED and ack.get_signed()
        assert swarm.vehicles[0].armed
        # A client without the key cannot read the vehicle's (signed) output.
        assert good.codec.stats.dropped.get("signature", 0) == 0


async def test_signed_output_is_rejected_by_a_client_with_another_key(ports, client_factory):
    base, local = ports(1)
    async with MockSwarm(count=1, base_port=base, local_port_base=local, boot=FAST_BOOT, signing=KEY):
        other = await client_factory(base, vehicle_port=local, signing=SigningConfig.from_hex(OTHER_KEY))
        await asyncio.sleep(1.0)
        assert other.datagrams > 10
        assert not other.messages.get("HEARTBEAT")
        assert other.codec.stats.dropped["signature"] > 10


@pytest.mark.parametrize("policy", ["first", "last"])
async def test_partner_address_policy(ports, client_factory, policy):
    """PX4 latches the first sender as its partner; 'last' follows whoever spoke last."""
    base, local = ports(1)
    async with MockSwarm(count=1, base_port=base, local_port_base=local, boot=FAST_BOOT, partner=policy):
        a = await client_factory(base, vehicle_port=local)
        other_port = base + 7 if base + 7 < 60000 else base - 7
        b = await client_factory(other_port, vehicle_port=local)
        await a.wait("HEARTBEAT")
        a.send(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
        await asyncio.sleep(0.2)
        b.send(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
        await asyncio.sleep(0.3)
        n_a, n_b = a.datagrams, b.datagrams
        await asyncio.sleep(0.5)
        if policy == "first":
            assert a.datagrams > n_a + 20 and b.datagrams == n_b
        else:
            assert b.datagrams > n_b + 20 and a.datagrams == n_a
