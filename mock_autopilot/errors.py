"""The mock's own errors, each with the exit code ``mock-autopilot`` ends with.

The mock stands alone (it imports nothing of dgf-mav), so it has its own small tree:

    MockError            anything the mock refuses or cannot do: exit 4
    ├── BadInput         bad arguments or input files: exit 2
    └── BindError        a UDP port cannot be bound (in use, not permitted): exit 3
"""
from __future__ import annotations

__all__ = ["BadInput", "BindError", "MockError"]


class MockError(Exception):
    exit_code = 4


class BadInput(MockError, ValueError):
    exit_code = 2


class BindError(MockError, OSError):
    exit_code = 3
