"""The product's one exception tree, mapped to exit codes in one place (:mod:`dgf_mav.cli.main`).

::

    DgfMavError                 base; exit 1 unless a subclass says otherwise
    ├── InputError              bad input from the user: exit 2
    │   ├── MissionError        mission file invalid (names file and field)
    │   └── UrlError            a --connect / --mqtt URL that cannot be parsed
    ├── LinkError               the vehicles cannot be flown: exit 3 — no heartbeat, lost vehicles,
    │   │                       an autopilot that is neither PX4 nor ArduPilot, unsafe failsafe
    │   │                       parameters (flight/backstops), a child process (mock, SITL) that died
    │   ├── CommandError        a command refused or never acknowledged (carries id and result)
    │   └── NotConnected        no heartbeat from a vehicle yet, so it cannot be addressed
    └── InternalError           a flight task raised or hung, a socket callback raised, the record
                                or tlog could not be written; the safe stop was made and the
                                record says which task and why (``internal_error``): exit 4

A stall (the process held longer than ``stall_limit_s``) is not an error but an abort: the
safe stop is made and the run exits 1 with ``aborted: stall`` in metrics.json.

Anything else that escapes is a bug, reported in one line and mapped to exit 4 too.
Messages are one line and say what to fix; tracebacks are only shown with ``--debug``.
"""
from __future__ import annotations

__all__ = ["CommandError", "DgfMavError", "InputError", "InternalError", "LinkError", "MissionError",
           "NotConnected", "UrlError"]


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


class CommandError(LinkError):
    """A command was refused or never acknowledged."""

    def __init__(self, message: str, *, command: int, result: int | None) -> None:
        super().__init__(message)
        self.command = command
        self.result = result


class NotConnected(LinkError):
    """A vehicle has not sent a heartbeat yet, so there is no address to send to."""


class InternalError(DgfMavError):
    """A task of the flight failed (a bug or a broken dependency); the vehicles were stopped safely."""

    exit_code = 4
