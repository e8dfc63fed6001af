"""Argument types and defaults shared by the subcommands (sim, fly, sweep, report).

argparse turns an ``ArgumentTypeError`` into the one-line ``error: argument --x: ...`` with
exit code 2, which is exactly the contract for bad input, so validation lives in these types.
"""
from __future__ import annotations

import argparse
import math
from datetime import datetime, timezone
from pathlib import Path

__all__ = ["add_common", "default_out_dir", "fraction", "milliseconds", "non_negative_float", "positive_float",
           "positive_int"]


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text}")
    return value


def _number(text: str, what: str = "a number") -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None


def positive_float(text: str) -> float:
    value = _number(text)
    if not value > 0 or math.isinf(value):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


def non_negative_float(text: str) -> float:
    value = _number(text)
    if not value >= 0 or math.isinf(value):
        raise argparse.ArgumentTypeError(f"must be zero or a positive number, got {text}")
    return value


def fraction(text: str) -> float:
    """A probability such as a loss rate: 0 <= p < 1 (1 would lose everything)."""
    value = _number(text)
    if not 0.0 <= value < 1.0:
        raise argparse.ArgumentTypeError(f"must be in [0, 1), got {text}")
    return value


def milliseconds(text: str) -> float:
    """A delay in ms, 0-1000: longer is no longer a link but an outage."""
    value = _number(text, "a number of milliseconds")
    if not 0.0 <= value <= 1000.0:
        raise argparse.ArgumentTypeError(f"must be within 0-1000 ms, got {text}")
    return value


def speed_spread(text: str) -> float:
    """A velocity std in m/s, 0-2: more is no longer an estimator error but a broken one."""
    value = _number(text, "a speed in m/s")
    if not 0.0 <= value <= 2.0:
        raise argparse.ArgumentTypeError(f"must be within 0-2 m/s, got {text}")
    return value


def default_out_dir(mission_name: str) -> Path:
    """``runs/<mission>-<UTC timestamp>/`` so repeated runs never overwrite each other."""
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    return Path("runs") / f"{mission_name}-{stamp}"


def add_common(parser: argparse.ArgumentParser) -> None:
    """``--quiet`` and ``--debug``, the same on every subcommand."""
    parser.add_argument("--quiet", action="store_true", help="only errors and the final summary")
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
