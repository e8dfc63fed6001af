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

state (the flight's snapshot, ``Flight._publish`` in :mod:`dgf_mav.flight.flight`)::

    {"mission": "two_holes", "seq": 17, "t": 12.35, "phase": "dgf", "paused": false, "n": 8,
     "holes": ["A", "B"],
     "vehicles": [{"id": 0, "q": [north, east], "alt": 10.0, "p": [v_north, v_east],
                   "state": 3, "hole": "A", "passed": false, "active": true}, ...]}

    q/p in the mission frame (m, m/s); state 0 flock, 1 S1, 2 S2, 3 S3 passing, 4 S4 waiting;
    hole is the assigned hole's name or null; active is false for stale/excluded vehicles.

events (``kind`` says which; ``t`` is mission time in seconds, null for bridge notices;
flight events also carry ``flight_t``, the flight's own clock)::

    {"mission": "two_holes", "seq": 5, "t": 31.2, "kind": "assign", "uav": 3, "hole": "A"}

    game: decision, assign (uav, hole), queue_open, grant (uav, hole: S3 granted), cross
    (uav, hole); flight: ready, armed, climb, start, dgf_end, hold, land, landed, end (with
    "metrics": {...}); faults: stale, failsafe, vehicle_back, stall; operator: command,
    command_rejected, pause, resume, abort, land_requested; bridge: bad_command (with
    "reason"), mqtt_reconnected (with "stats", sent first after every reconnect).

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
