"""``fly --mqtt``: state and events reach a real broker, an operator ``abort`` stops the flight."""
import asyncio
import json
import os
import subprocess
import sys

import aiomqtt
import pytest

from tests.mqtt.conftest import broker  # noqa: F401  (the real mosquitto fixture)

from .conftest import MISSIONS, ROOT, SCALE, metrics

pytestmark = pytest.mark.slow


async def test_operator_abort_over_mqtt(broker, tmp_path) -> None:  # noqa: F811
    out = tmp_path / "run"
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "dgf_mav.cli", "fly", str(MISSIONS / "two_holes.yaml"), "--time-scale", str(SCALE),
        "--mqtt", broker.url, "--out", str(out), "--quiet", cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        env=dict(os.environ, PYTHONUNBUFFERED="1"))
    kinds: list[str] = []
    states = 0
    host, port = broker.url.removeprefix("mqtt://").rsplit(":", 1)
    try:
        async with aiomqtt.Client(host, int(port)) as client:
            await client.subscribe("dgf/two_holes/#", qos=1)
            async with asyncio.timeout(120):
                async for message in client.messages:
                    topic = str(message.topic)
                    if topic.endswith("/state"):
                        states += 1
                    elif topic.endswith("/events"):
                        event = json.loads(message.payload)
                        kinds.append(event["kind"])
                        if event["kind"] == "start":
                            await asyncio.sleep(1.0)
                            await client.publish("dgf/two_holes/cmd", "abort", qos=1)
                        if event["kind"] == "end":
                            break
        _, err = await asyncio.wait_for(proc.communicate(), 60)
    finally:
        if proc.returncode is None:
            proc.kill()
            await proc.wait()
    assert proc.returncode == 1, err
    assert states > 0
    assert {"start", "abort", "hold", "end"} <= set(kinds)
    m = metrics(out)
    assert m["aborted"] == "operator" and not m["success"]
