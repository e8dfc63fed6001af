"""The product's one exception tree, mapped to exit codes in one place (:mod:`dgf_mav.cli`).

::

    DgfMavError                 base; exit 1 unless a subclass says otherwise
    ├── InputError              bad input from the user: exit 2
    │   ├── MissionError        mission file invalid (names file and field)
    │   └── UrlError            a --connect / --mqtt URL that cannot be parsed
    └── LinkError               MAVLink link failure: no heartbeat, lost vehicles: exit 3

Messages are one line and say what to fix; tracebacks are only shown with ``--debug``.
"""
from __future__ import annotations


class DgfMavError(Exception):
    """Base of every error the product raises on purpose."""

    exit_code: int = 1


class InputError(DgfMavError):
    """The user gave us something we cannot use (file, argument, URL)."""

    exit_code = 2


class MissionError(InputError):
    """A mission file failed validation; the message names the file and the field."""


class UrlError(InputError):
    """A connection URL is malformed or uses an unsupported scheme."""


class LinkError(DgfMavError):
    """Vehicles did not answer, or were lost, over MAVLink."""

    exit_code = 3
