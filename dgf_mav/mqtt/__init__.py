"""Live MQTT telemetry out of a flight and operator commands into it.

Topics (``<mission>`` is the mission's ``name``)::

    dgf/<mission>/state   QoS 0, <= 10 Hz  latest swarm snapshot (newest wins; older ones dropped)
    dgf/<mission>/events  QoS 1            game decisions, passes, failsafes, stale vehicles,
                                           start/end (end carries the metrics), bridge notices
    dgf/<mission>/cmd     QoS 1, inbound   pause | resume | abort | land
    dgf/<mission>/status  QoS 1, retained  {"online": true|false, "mission": ...}; the broker
                                           publishes the offline form as our last will

Payloads are UTF-8 JSON objects (NaN/inf become null). Every state and event payload carries
``mission`` and ``seq``; ``seq`` counts per topic from 1 for the life of the bridge, so a gap
in ``events`` seq means events were dropped while the broker was unreachable, and a repeated
seq is a QoS 1 redelivery (deduplicate on it). Everything else is the flight's own dict:

state::

    {"mission": "two_holes", "seq": 17, "t": 12.35,
     "vehicles": [{"id": 0, "q": [north, east], "p": [v_north, v_east], "alt": 10.0,
                   "state": 3, "hole": "A", "passed": false}, ...], ...}

events (``kind`` says which; ``t`` is mission time in seconds, null for bridge notices)::

    {"mission": ..., "seq": 5, "t": 31.2, "kind": "assign", "uav": 3, "hole": "A"}
    kinds from the flight: start, assign, grant, pass, stale, failsafe, pause, resume, abort,
    land, end (with "metrics": {...}); from the bridge: command (a command was received and
    handed to the flight), bad_command (with "reason"), mqtt_reconnected (with "stats")

cmd accepts plain text ``pause`` or JSON ``{"cmd": "pause"}`` (case-insensitive). Anything
else is dropped, counted in ``bridge.stats.bad_commands``, and announced as a ``bad_command``
event, because guessing at an operator's intent over a swarm is worse than ignoring it.

Broker URL: ``mqtt://[user:pass@]host[:1883]`` or ``mqtts://...[:8883]`` with optional
``?ca=/path/ca.pem``, ``?insecure=1`` (TLS without host-name verification), ``?client_id=``.
"""
from dgf_mav.mqtt._bridge import BridgeStats, MqttBridge, Topics
from dgf_mav.mqtt._commands import COMMANDS, BadCommand, parse_command
from dgf_mav.mqtt._url import BrokerUrl, parse_broker_url

__all__ = ["COMMANDS", "BadCommand", "BridgeStats", "BrokerUrl", "MqttBridge", "Topics", "parse_broker_url",
           "parse_command"]
