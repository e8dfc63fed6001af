"""Strict JSON for everything we write or publish (records, metrics.json, MQTT, the web view).

Why one module: readers on the other side (dashboards, browsers, ``json.loads`` in tests) parse
strict JSON, so NaN/inf must become ``null`` and numpy values plain numbers — the same rule
everywhere, or one consumer sees what another never does.
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["dumps", "finite"]


def _default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return finite(value.tolist())
    if isinstance(value, np.generic):
        return finite(value.item())
    if isinstance(value, (set, frozenset)):
        return sorted(value, key=str)
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def finite(value: Any) -> Any:
    """``value`` with every non-finite float (also inside containers and arrays) replaced by None."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite(v) for v in value]
    if isinstance(value, np.ndarray) and value.dtype.kind == "f":
        return finite(value.tolist())
    if isinstance(value, np.floating):
        return finite(float(value))
    return value


def dumps(value: Any, *, indent: int | None = None, compact: bool = False) -> str:
    """Strict JSON text of ``value`` (numpy values, paths and sets allowed)."""
    separators = (",", ":") if compact else None
    return json.dumps(finite(value), default=_default, indent=indent, separators=separators, allow_nan=False)
