"""Waiting on conditions (never on wall-clock sleeps) and a plain aiomqtt subscriber."""
from __future__ import annotations

import asyncio
import json
from typing import Any, Callable

import aiomqtt


async def until(condition: Callable[[], bool], timeout: float = 20.0, what: str = "condition") -> None:
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout
    while not condition():
        if loop.time() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        await asyncio.sleep(0.02)


class Subscriber:
    """Collects JSON payloads per topic in the background, like a dashboard would."""

    def __init__(self, port: int, topics: list[str], **client_args: Any) -> None:
        self.port = port
        self.topics = topics
        self.client_args = client_args
        self.messages: dict[str, list[dict[str, Any]]] = {t: [] for t in topics}
        self.arrived: dict[str, list[float]] = {t: [] for t in topics}  # loop time of each message
        self.raw: list[tuple[str, bytes]] = []
        self._task: asyncio.Task[None] | None = None
        self._ready = asyncio.Event()

    async def __aenter__(self) -> "Subscriber":
        self._task = asyncio.create_task(self._run())
        await asyncio.wait_for(self._ready.wait(), 15)
        return self

    async def __aexit__(self, *exc: object) -> None:
        assert self._task is not None
        self._task.cancel()
        await asyncio.gather(self._task, return_exceptions=True)

    async def _run(self) -> None:
        async with aiomqtt.Client("127.0.0.1", self.port, **self.client_args) as client:
            for topic in self.topics:
                await client.subscribe(topic, qos=1)
            self._ready.set()
            async for message in client.messages:
                payload = bytes(message.payload)  # type: ignore[arg-type]
                self.raw.append((str(message.topic), payload))
                for topic in self.topics:
                    if message.topic.matches(topic):
                        self.messages[topic].append(json.loads(payload))
                        self.arrived[topic].append(asyncio.get_running_loop().time())

    def kinds(self, topic: str) -> list[str]:
        return [m.get("kind") for m in self.messages[topic]]


async def publish(port: int, topic: str, payloads: list[bytes | str]) -> None:
    async with aiomqtt.Client("127.0.0.1", port) as client:
        for payload in payloads:
            await client.publish(topic, payload, qos=1)
