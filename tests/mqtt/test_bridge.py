"""The bridge against a real broker process: delivery, commands, auth, and the broker dying."""
from __future__ import annotations

import asyncio
import logging

import numpy as np

from dgf_mav.mqtt import MqttBridge
from tests.mqtt.conftest import Broker, free_port
from tests.mqtt.helpers import Subscriber, publish, until

FAST = {"backoff_initial_s": 0.05, "backoff_max_s": 0.5}


def snapshot(t: float, n: int = 3) -> dict:
    return {"t": t, "vehicles": [{"id": i, "q": np.array([t, float(i)]), "p": [1.0, 0.0], "state": 0,
                                  "hole": None, "passed": False} for i in range(n)]}


async def test_state_and_events_reach_a_separate_subscriber(broker: Broker) -> None:
    async with Subscriber(broker.port, ["dgf/m1/state", "dgf/m1/events"]) as sub:
        async with MqttBridge(broker.url, "m1", **FAST) as bridge:
            assert await bridge.wait_connected(15)
            bridge.publish_event({"t": 0.0, "kind": "start", "n": 3})
            bridge.publish_state(snapshot(0.1))
            bridge.publish_event({"t": 4.2, "kind": "assign", "uav": 1, "hole": "A"})
            bridge.publish_event({"t": 9.0, "kind": "end", "metrics": {"success": True, "passage_time_s": float("nan")}})
            await until(lambda: len(sub.messages["dgf/m1/events"]) == 3 and sub.messages["dgf/m1/state"],
                        what="state and 3 events")
    events = sub.messages["dgf/m1/events"]
    assert [e["kind"] for e in events] == ["start", "assign", "end"]
    assert [e["seq"] for e in events] == [1, 2, 3]
    assert all(e["mission"] == "m1" for e in events)
    assert events[2]["metrics"] == {"success": True, "passage_time_s": None}  # strict JSON
    state = sub.messages["dgf/m1/state"][0]
    assert state["t"] == 0.1 and state["vehicles"][2]["q"] == [0.1, 2.0] and state["seq"] == 1


async def test_state_is_rate_limited_to_the_newest_snapshot(broker: Broker) -> None:
    async with Subscriber(broker.port, ["dgf/m2/state"]) as sub:
        async with MqttBridge(broker.url, "m2", **FAST) as bridge:
            assert await bridge.wait_connected(15)
            for k in range(200):  # one burst, faster than any control loop
                bridge.publish_state(snapshot(k * 0.01))
            await until(lambda: bridge.pending == 0 and bridge.stats.states_sent >= 1, what="state drained")
            await until(lambda: len(sub.messages["dgf/m2/state"]) == bridge.stats.states_sent, what="delivery")
    assert bridge.stats.states_throttled == 199
    assert bridge.stats.states_sent == 1
    assert sub.messages["dgf/m2/state"][-1]["t"] == 1.99  # the newest, not the first


async def test_socket_has_tcp_nodelay(broker: Broker) -> None:
    async with MqttBridge(broker.url, "m3", **FAST) as bridge:
        assert await bridge.wait_connected(15)
        assert bridge.socket_nodelay is True


async def test_commands_reach_the_flight_and_malformed_ones_are_counted(broker: Broker) -> None:
    async with Subscriber(broker.port, ["dgf/m4/events"]) as sub:
        async with MqttBridge(broker.url, "m4", **FAST) as bridge:
            assert await bridge.wait_connected(15)
            await publish(broker.port, "dgf/m4/cmd",
                          [b"pause", b"jump", b'{"cmd": "resume"}', b"{broken", b'{"cmd": 3}', "ABORT", b"land"])
            received: list[str] = []

            async def consume() -> None:
                async for name in bridge.commands():
                    received.append(name)
                    if len(received) == 4:
                        return

            await asyncio.wait_for(consume(), 20)
            await until(lambda: bridge.stats.bad_commands == 3, what="3 bad commands counted")
            await until(lambda: sub.kinds("dgf/m4/events").count("bad_command") == 3, what="bad_command events")
    assert received == ["pause", "resume", "abort", "land"]
    assert bridge.stats.commands == 4
    reasons = [e["reason"] for e in sub.messages["dgf/m4/events"] if e["kind"] == "bad_command"]
    assert any("unknown command 'jump'" in r for r in reasons)
    assert any("malformed JSON" in r for r in reasons)


async def test_username_and_password_authenticate(auth_broker: Broker) -> None:
    async with Subscriber(auth_broker.port, ["dgf/m5/events"], username="pilot", password="s3cret") as sub:
        async with MqttBridge(auth_broker.url_for("pilot", "s3cret"), "m5", **FAST) as bridge:
            assert await bridge.wait_connected(15)
            bridge.publish_event({"t": 0.0, "kind": "start"})
            await until(lambda: sub.kinds("dgf/m5/events") == ["start"], what="authenticated delivery")


async def test_wrong_password_is_reported_and_the_bridge_keeps_retrying(auth_broker: Broker, caplog) -> None:
    caplog.set_level(logging.DEBUG, logger="dgf_mav.mqtt")
    async with MqttBridge(auth_broker.url_for("pilot", "wrong"), "m6", **FAST) as bridge:
        await until(lambda: bridge.stats.connect_failures >= 3, what="repeated connection attempts")
        bridge.publish_event({"t": 1.0, "kind": "start"})  # still accepted, queued for later
        assert not bridge.connected and bridge.pending == 1
    assert "password" in (bridge.stats.last_error or "").lower()
    warnings = [r for r in caplog.records if r.levelno == logging.WARNING]
    assert any("check the user name and password" in r.getMessage() for r in warnings)
    assert all("wrong" not in r.getMessage() for r in caplog.records)  # the password itself is never logged


async def test_no_broker_at_all_never_blocks_the_caller() -> None:
    port = free_port()  # nothing listens here
    async with MqttBridge(f"mqtt://127.0.0.1:{port}", "m7", queue_size=10, **FAST) as bridge:
        for k in range(1000):
            bridge.publish_event({"t": k, "kind": "pass", "uav": k % 8})
            bridge.publish_state(snapshot(k))
        assert bridge.pending == 11
        await until(lambda: bridge.stats.connect_failures >= 2, what="retries")
    assert bridge.stats.events_dropped == 990
    assert bridge.stats.states_dropped == 999


async def test_broker_killed_mid_stream_then_restarted(broker: Broker) -> None:
    async with MqttBridge(broker.url, "m8", queue_size=100, **FAST) as bridge:
        async with Subscriber(broker.port, ["dgf/m8/events"]) as sub:
            assert await bridge.wait_connected(15)
            bridge.publish_event({"t": 0.0, "kind": "start"})
            await until(lambda: sub.kinds("dgf/m8/events") == ["start"], what="first event")
            broker.kill()
            await until(lambda: not bridge.connected, what="bridge to notice the dead broker")
        # A burst while the broker is gone: every call returns at once, the excess is counted.
        for k in range(5000):
            bridge.publish_event({"t": float(k), "kind": "pass", "uav": k})
            bridge.publish_state(snapshot(float(k)))
        assert bridge.stats.events_dropped == 4900
        assert bridge.stats.states_dropped == 4999
        assert bridge.pending == 101
        assert bridge.stats.disconnects == 1
        broker.start()
        # The queued backlog goes out; who sees it depends on who subscribes first, so check the
        # bridge's count, then check live flow with a subscriber that is surely there.
        await until(lambda: bridge.stats.connects == 2 and bridge.stats.events_sent == 1 + 100
                    and bridge.stats.states_sent == 1, what="reconnect and drain")
        assert bridge.pending == 0
        async with Subscriber(broker.port, ["dgf/m8/events", "dgf/m8/state"]) as sub2:
            bridge.publish_event({"t": 9999.0, "kind": "end"})
            bridge.publish_state(snapshot(9999.0))
            await until(lambda: "end" in sub2.kinds("dgf/m8/events"), what="events after restart")
            await until(lambda: len(sub2.messages["dgf/m8/state"]) >= 1, what="state after restart")
    end = sub2.messages["dgf/m8/events"][-1]
    assert end["seq"] == 1 + 5000 + 1 + 1  # start, the burst, the reconnect notice, end: gaps show drops
    assert sub2.messages["dgf/m8/state"][-1]["t"] == 9999.0
