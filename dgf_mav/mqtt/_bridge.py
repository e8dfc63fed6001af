"""The bridge between one flight and one MQTT broker.

The flight calls :meth:`MqttBridge.publish_state` / :meth:`MqttBridge.publish_event` from its
control loop. Those calls only append to memory and return: the broker being slow, down or
refusing us must never cost the flight a control step. One background task owns the
connection, drains the queues, and reconnects with jittered exponential backoff; what could
not be kept is counted in :attr:`MqttBridge.stats` rather than blocking anyone.
"""
from __future__ import annotations

import asyncio
import collections
import logging
import random
import socket
import threading
import time
import uuid
from typing import Any, AsyncIterator

import aiomqtt

from dgf_mav.mqtt._commands import BadCommand, parse_command
from dgf_mav.mqtt._topics import NODELAY, BridgeStats, Topics, describe, encode
from dgf_mav.mqtt._url import BrokerUrl, parse_broker_url

__all__ = ["BridgeStats", "MqttBridge", "Topics", "encode"]

log = logging.getLogger("dgf_mav.mqtt")

class MqttBridge:
    """Live telemetry out, operator commands in; an ``async with`` block around a flight.

    ``async with MqttBridge(url, mission_name) as bridge`` returns at once, connected or not;
    the URL is validated in the constructor so a typo is a one-line :class:`UrlError` before
    anything flies.
    """

    def __init__(
        self,
        url: str,
        mission_name: str,
        *,
        queue_size: int = 1000,
        state_rate_hz: float = 10.0,
        keepalive: int = 10,
        backoff_initial_s: float = 0.25,
        backoff_max_s: float = 10.0,
        publish_timeout_s: float = 5.0,
        command_queue_size: int = 64,
    ) -> None:
        self.broker: BrokerUrl = parse_broker_url(url)
        self._tls = self.broker.ssl_context()
        if not mission_name or any(c in mission_name for c in "/+#"):
            raise ValueError(f"mission name {mission_name!r} cannot be an MQTT topic level")
        if queue_size < 1 or state_rate_hz <= 0:
            raise ValueError("queue_size must be >= 1 and state_rate_hz > 0")
        self.topics = Topics(mission_name)
        self.stats = BridgeStats()
        self._period = 1.0 / min(state_rate_hz, 10.0)
        self._keepalive = keepalive
        self._backoff = (backoff_initial_s, backoff_max_s)
        self._publish_timeout = publish_timeout_s
        self._client_id = self.broker.client_id or f"dgf-{mission_name}-{uuid.uuid4().hex[:8]}"
        self._events: collections.deque[bytes] = collections.deque()
        self._queue_size = queue_size
        self._event_seq = 0
        self._state: dict[str, Any] | None = None
        self._state_seq = 0
        self._next_state_at = 0.0
        self._commands: asyncio.Queue[str] = asyncio.Queue(maxsize=command_queue_size)
        self._loop: asyncio.AbstractEventLoop | None = None
        self._loop_thread: int | None = None
        self._wake: asyncio.Event | None = None
        self._connected = asyncio.Event()
        self._client: aiomqtt.Client | None = None
        self._task: asyncio.Task[None] | None = None
        self._wake_handle: asyncio.TimerHandle | None = None
        self._failures_in_row = 0
        self._stopping = False

    # -- lifecycle -------------------------------------------------------------------------

    async def __aenter__(self) -> "MqttBridge":
        self._loop = asyncio.get_running_loop()
        self._loop_thread = threading.get_ident()
        self._wake = asyncio.Event()
        self._task = asyncio.create_task(self._run(), name=f"mqtt-bridge-{self.topics.mission}")
        return self

    async def __aexit__(self, *exc_info: object) -> None:
        await self.close()

    async def close(self, *, flush_timeout_s: float = 2.0) -> None:
        """Give queued events (the final ``end`` with metrics) a moment to leave, then stop."""
        if self._task is None:
            return
        deadline = time.monotonic() + flush_timeout_s
        while self.pending and self.connected and time.monotonic() < deadline and not self._task.done():
            await asyncio.sleep(0.02)
        client = self._client if self.connected else None
        if client is not None:
            try:
                await client.publish(self.topics.status, encode({"online": False, "mission": self.topics.mission}),
                                     qos=1, retain=True, timeout=min(1.0, flush_timeout_s))
            except (aiomqtt.MqttError, asyncio.TimeoutError):
                pass
        task, self._task = self._task, None
        self._stopping = True
        # Python 3.11's asyncio.wait_for (used inside aiomqtt) can swallow a cancellation that
        # races with completion, so one cancel() is not enough: repeat until the task is gone.
        while not task.done():
            task.cancel()
            await asyncio.wait({task}, timeout=0.2)
        if not task.cancelled() and task.exception() is not None:
            log.debug("MQTT bridge task ended with %r", task.exception())
        if self._wake_handle is not None:
            self._wake_handle.cancel()
        self._connected.clear()

    @property
    def connected(self) -> bool:
        return self._connected.is_set()

    @property
    def pending(self) -> int:
        """Messages waiting for the broker."""
        return len(self._events) + (self._state is not None)

    async def wait_connected(self, timeout: float | None = None) -> bool:
        """For start-up messages and tests; the flight itself never needs to wait."""
        try:
            await asyncio.wait_for(self._connected.wait(), timeout)
        except asyncio.TimeoutError:
            return False
        return True

    @property
    def socket_nodelay(self) -> bool | None:
        """Whether the live broker socket has TCP_NODELAY (None when not connected)."""
        client = self._client
        sock = client._client.socket() if client is not None and self.connected else None  # noqa: SLF001
        if not isinstance(sock, socket.socket):
            return None
        return bool(sock.getsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY))

    # -- the flight's side: never blocks, never raises for broker trouble --------------------

    def publish_state(self, snapshot: dict[str, Any]) -> None:
        """Offer the latest swarm snapshot; only the newest is kept, sent at most 10 per second.

        The bridge holds the dict until it is sent: hand over a fresh one each time.
        """
        if self._state is not None:
            if self.connected:
                self.stats.states_throttled += 1
            else:
                self.stats.states_dropped += 1
        self._state = snapshot
        self._kick()

    def publish_event(self, event: dict[str, Any]) -> None:
        """Queue an event (QoS 1); when the queue is full the oldest is dropped and counted."""
        self._event_seq += 1
        try:
            payload = encode({"mission": self.topics.mission, "seq": self._event_seq, **event})
        except (TypeError, ValueError):
            self.stats.unencodable += 1
            return
        if len(self._events) >= self._queue_size:
            self._events.popleft()
            self.stats.events_dropped += 1
        self._events.append(payload)
        self._kick()

    # Observer protocol the flight calls (``on_state``/``on_event``).
    on_state = publish_state
    on_event = publish_event

    async def commands(self) -> AsyncIterator[str]:
        """Operator commands, already validated: ``pause``, ``resume``, ``abort``, ``land``."""
        while True:
            yield await self._commands.get()

    def _kick(self) -> None:
        if self._wake is None or self._loop is None:
            return
        if threading.get_ident() == self._loop_thread:  # called from the loop's own thread
            self._wake.set()
        elif not self._loop.is_closed():
            self._loop.call_soon_threadsafe(self._wake.set)

    # -- the connection task ---------------------------------------------------------------

    def _new_client(self) -> aiomqtt.Client:
        will = aiomqtt.Will(self.topics.status, encode({"online": False, "mission": self.topics.mission}),
                            qos=1, retain=True)
        return aiomqtt.Client(
            self.broker.host,
            self.broker.port,
            username=self.broker.username,
            password=self.broker.password,
            identifier=self._client_id,
            keepalive=self._keepalive,
            timeout=self._publish_timeout,
            tls_context=self._tls,
            tls_insecure=self.broker.insecure if self.broker.tls else None,
            will=will,
            clean_session=True,
            socket_options=[NODELAY],
        )

    async def _run(self) -> None:
        delay = self._backoff[0]
        while not self._stopping:
            client = self._new_client()
            try:
                async with client:
                    self._client = client
                    self._on_connected()
                    delay = self._backoff[0]
                    await self._session(client)
            except aiomqtt.MqttError as err:
                self._on_lost(err)
            except asyncio.CancelledError:
                raise
            except Exception as err:  # a bug here must not take the flight down with it
                log.exception("MQTT bridge: unexpected error; reconnecting")
                self._on_lost(err)
            finally:
                self._connected.clear()
            # Equal jitter: never hammer a recovering broker in lock-step with other clients.
            await asyncio.sleep(delay / 2 + random.uniform(0, delay / 2))
            delay = min(delay * 2, self._backoff[1])

    def _on_connected(self) -> None:
        self.stats.connects += 1
        self._connected.set()
        if self._failures_in_row:
            log.info("MQTT %s: connected after %d failed attempt(s)", self.broker.display, self._failures_in_row)
        else:
            log.info("MQTT %s: connected", self.broker.display)
        self._failures_in_row = 0

    def _on_lost(self, err: BaseException) -> None:
        text = describe(err)
        was_connected = self.connected
        if was_connected:
            self.stats.disconnects += 1
        else:
            self.stats.connect_failures += 1
        repeated = text == self.stats.last_error and not was_connected
        self.stats.last_error = text
        self._failures_in_row += 0 if was_connected else 1
        what = "connection lost" if was_connected else "cannot connect"
        (log.debug if repeated else log.warning)("MQTT %s: %s: %s; retrying", self.broker.display, what, text)

    async def _session(self, client: aiomqtt.Client) -> None:
        await client.subscribe(self.topics.cmd, qos=1)
        await client.publish(self.topics.status, encode({"online": True, "mission": self.topics.mission}),
                             qos=1, retain=True)
        if self.stats.connects > 1:
            # Straight out, not through the queue: the notice must not evict a flight event.
            self._event_seq += 1
            await client.publish(self.topics.events, encode({
                "mission": self.topics.mission, "seq": self._event_seq, "t": None, "kind": "mqtt_reconnected",
                "stats": self.stats.as_dict()}), qos=1)
        self._wake.set()  # type: ignore[union-attr]
        receiver = asyncio.create_task(self._receive(client), name="mqtt-receive")
        sender = asyncio.create_task(self._send(client), name="mqtt-send")
        try:
            done, _ = await asyncio.wait({receiver, sender}, return_when=asyncio.FIRST_COMPLETED)
        finally:
            for task in (receiver, sender):
                task.cancel()
            await asyncio.gather(receiver, sender, return_exceptions=True)
        for task in done:
            task.result()
        raise aiomqtt.MqttError("session ended")

    async def _receive(self, client: aiomqtt.Client) -> None:
        async for message in client.messages:
            try:
                name = parse_command(message.payload)  # type: ignore[arg-type]
            except BadCommand as err:
                self.stats.bad_commands += 1
                log.warning("MQTT %s: ignored command: %s", self.topics.cmd, err)
                self.publish_event({"t": None, "kind": "bad_command", "reason": str(err)})
                continue
            self.stats.commands += 1
            try:  # the flight announces what it did with it (its own "command" event)
                self._commands.put_nowait(name)
            except asyncio.QueueFull:
                self.stats.commands_dropped += 1

    async def _send(self, client: aiomqtt.Client) -> None:
        assert self._wake is not None and self._loop is not None
        while True:
            await self._wake.wait()
            self._wake.clear()
            while self._events:
                payload = self._events.popleft()
                try:
                    await client.publish(self.topics.events, payload, qos=1)
                except BaseException:
                    self._requeue(payload)
                    raise
                self.stats.events_sent += 1
            if self._state is None:
                continue
            wait = self._next_state_at - self._loop.time()
            if wait > 0:
                self._wake_later(wait)
                continue
            snapshot, self._state = self._state, None
            self._state_seq += 1
            try:
                payload = encode({"mission": self.topics.mission, "seq": self._state_seq, **snapshot})
            except (TypeError, ValueError):
                self.stats.unencodable += 1
                continue
            self._next_state_at = self._loop.time() + self._period
            await client.publish(self.topics.state, payload, qos=0)
            self.stats.states_sent += 1
            if self._events:
                self._wake.set()

    def _requeue(self, payload: bytes) -> None:
        """An event in flight when the link broke goes back to the front (QoS 1: at least once)."""
        if len(self._events) >= self._queue_size:
            self.stats.events_dropped += 1
        else:
            self._events.appendleft(payload)

    def _wake_later(self, delay: float) -> None:
        assert self._loop is not None and self._wake is not None
        now = self._loop.time()
        handle = self._wake_handle
        if handle is not None and not handle.cancelled() and handle.when() > now:
            if handle.when() <= now + delay + 1e-3:
                return  # an earlier wake-up is already due
            handle.cancel()
        self._wake_handle = self._loop.call_later(delay, self._wake.set)
