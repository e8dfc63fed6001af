"""The swarm in a browser: a live page during ``fly --view`` and the same page replaying a record.

:mod:`scene` turns a mission and a frame into what the page draws (walls, holes, queues);
:mod:`hub` is the flight observer that fans frames out at most 10 times a second without ever
making the control loop wait; :mod:`replay` reads a record as the same frames; :mod:`access`
holds the binding and token rules; :mod:`server` is the aiohttp app; ``static/`` the page.
"""
from dgf_mav.view.access import Access, Bind, parse_bind
from dgf_mav.view.hub import LiveHub, ViewStats
from dgf_mav.view.replay import ReplaySource
from dgf_mav.view.server import ViewServer

__all__ = ["Access", "Bind", "LiveHub", "ReplaySource", "ViewServer", "ViewStats", "parse_bind"]
