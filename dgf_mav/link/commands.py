"""MAVLink command protocol: COMMAND_LONG out, COMMAND_ACK back, matched, retried, timed.

The rules (mavlink.io "Command Protocol") that matter with real autopilots:
- One command of a given id in flight per vehicle; an ack carries only the command id (and,
  in MAVLink 2, the target system/component of the original sender), so the pair
  (command id, our sysid/compid) is the match key. Acks addressed to another GCS are ignored.
- No ack in time → resend with ``confirmation`` incremented, backing off exponentially.
- ``MAV_RESULT_IN_PROGRESS`` means "received, working on it": stop resending, wait longer.
- ``TEMPORARILY_REJECTED`` is worth retrying (PX4 says it while it is still booting);
  ``DENIED``, ``UNSUPPORTED`` and ``FAILED`` are final.
Round-trip times of first-try acks feed the uplink-delay estimate.
"""
from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from dgf_mav.errors import CommandError  # re-exported: callers catch it from here too

RESULT_NAMES = {v.name.removeprefix("MAV_RESULT_"): k for k, v in mavlink.enums["MAV_RESULT"].items()}
_RESULT_TEXT = {k: v.name.removeprefix("MAV_RESULT_") for k, v in mavlink.enums["MAV_RESULT"].items()}
_RETRYABLE = {mavlink.MAV_RESULT_TEMPORARILY_REJECTED}


def result_name(result: int) -> str:
    return _RESULT_TEXT.get(result, str(result))


def command_name(command: int) -> str:
    entry = mavlink.enums["MAV_CMD"].get(command)
    return entry.name.removeprefix("MAV_CMD_") if entry else str(command)


@dataclass(frozen=True)
class RetryPolicy:
    """Ack timeout and backoff, in wall seconds: these waits are about the network."""

    timeout: float = 0.4
    backoff: float = 1.6
    max_timeout: float = 2.0
    attempts: int = 6
    in_progress_timeout: float = 10.0


class CommandSender:
    """Sends commands to one vehicle and resolves them from its COMMAND_ACKs."""

    def __init__(
        self,
        send: Callable[[mavlink.MAVLink_message], None],
        mav: mavlink.MAVLink,
        *,
        own_sysid: int,
        own_compid: int,
        policy: RetryPolicy = RetryPolicy(),
        on_rtt: Callable[[float], None] | None = None,
        label: str = "vehicle",
    ) -> None:
        self._send = send
        self._mav = mav
        self.own = (own_sysid, own_compid)
        self.policy = policy
        self.on_rtt = on_rtt
        self.label = label
        self._pending: dict[int, asyncio.Queue[mavlink.MAVLink_command_ack_message]] = {}
        self._locks: dict[int, asyncio.Lock] = {}
        self.sent = 0
        self.retries = 0
        self.acks = 0
        self.stray_acks = 0

    def on_ack(self, ack: mavlink.MAVLink_command_ack_message) -> None:
        """Feed every COMMAND_ACK from this vehicle here."""
        target = (getattr(ack, "target_system", 0), getattr(ack, "target_component", 0))
        if target[0] not in (0, self.own[0]) or target[1] not in (0, self.own[1]):
            self.stray_acks += 1  # another ground station's command
            return
        queue = self._pending.get(ack.command)
        if queue is None:
            self.stray_acks += 1
            return
        self.acks += 1
        queue.put_nowait(ack)

    async def command(
        self,
        command: int,
        params: tuple[float, ...] = (),
        *,
        target_system: int,
        target_component: int,
        policy: RetryPolicy | None = None,
    ) -> int:
        """Send and wait for the final ack; return MAV_RESULT (ACCEPTED) or raise CommandError."""
        policy = policy or self.policy
        p = tuple(params) + (0.0,) * (7 - len(params))
        lock = self._locks.setdefault(command, asyncio.Lock())
        async with lock:
            queue: asyncio.Queue = asyncio.Queue()
            self._pending[command] = queue
            try:
                return await self._exchange(command, p, target_system, target_component, policy, queue)
            finally:
                del self._pending[command]

    async def _exchange(self, command: int, p: tuple[float, ...], ts: int, tc: int, policy: RetryPolicy,
                        queue: asyncio.Queue) -> int:
        name = command_name(command)
        timeout = policy.timeout
        last_result: int | None = None
        for attempt in range(policy.attempts):
            msg = self._mav.command_long_encode(ts, tc, command, min(attempt, 255), *p)
            sent_at = time.monotonic()
            self._send(msg)
            self.sent += 1
            if attempt:
                self.retries += 1
            deadline = sent_at + timeout
            while True:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    break
                try:
                    ack = await asyncio.wait_for(queue.get(), remaining)
                except asyncio.TimeoutError:
                    break
                result = ack.result
                if attempt == 0 and self.on_rtt is not None:
                    self.on_rtt(time.monotonic() - sent_at)
                if result == mavlink.MAV_RESULT_ACCEPTED:
                    return result
                if result == mavlink.MAV_RESULT_IN_PROGRESS:
                    deadline = time.monotonic() + policy.in_progress_timeout
                    continue
                last_result = result
                if result in _RETRYABLE:
                    await asyncio.sleep(timeout)
                    break
                raise CommandError(
                    f"{self.label}: {name} refused: {result_name(result)}", command=command, result=result
                )
            timeout = min(timeout * policy.backoff, policy.max_timeout)
        why = f"last answer {result_name(last_result)}" if last_result is not None else "no COMMAND_ACK"
        raise CommandError(
            f"{self.label}: {name} failed after {policy.attempts} attempts ({why})", command=command, result=last_result
        )
