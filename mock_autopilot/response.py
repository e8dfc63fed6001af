"""Velocity-response profiles for the mock: which identified vehicle each mock vehicle imitates.

The profile files are the product's (``dgf-mav identify`` writes them; copies ship in
``mock_autopilot/profiles/`` because the mock must run without the product installed). Only
their ``response`` block is read: the parameters of the model the physics steps (dead time,
shaping lag, fast and slow first-order modes, feed-forward gain, acceleration limit, vertical
lag; or, with ``loop_p`` > 0, the autopilot's own velocity PID on a draggy point mass). A firmware's default is the profile identified on the real autopilot it impersonates.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import yaml

__all__ = ["Response", "load_response", "default_response", "responses_for", "SHIPPED", "IDEAL"]

SHIPPED = {"px4_sih": "px4_sih.yaml", "ardupilot_copter": "ardupilot_copter.yaml"}
FIRMWARE_DEFAULT = {"px4": "px4_sih", "ardupilot": "ardupilot_copter"}
_RANGES = {
    "delay": (0.0, 0.5), "shaping_tau": (0.0, 2.0), "fast_tau": (0.02, 3.0), "fast_gain": (0.2, 1.5),
    "slow_tau": (0.5, 60.0), "slow_gain": (-0.5, 1.0), "ff_gain": (0.0, 2.0), "accel_max": (0.5, 20.0),
    "z_tau": (0.02, 5.0), "z_gain": (0.2, 1.5),
    "loop_p": (0.0, 10.0), "loop_i": (0.0, 10.0), "loop_d": (0.0, 1.0), "drag": (0.0, 5.0), "thrust_tau": (0.0, 1.0),
}


@dataclass(frozen=True)
class Response:
    name: str = "ideal"
    delay: float = 0.0
    shaping_tau: float = 0.0
    fast_tau: float = 0.2
    fast_gain: float = 1.0
    slow_tau: float = 5.0
    slow_gain: float = 0.0
    ff_gain: float = 1.0
    accel_max: float = 5.0
    z_tau: float = 0.2
    z_gain: float = 1.0
    # The loop model (loop_p > 0): the autopilot's velocity PID on a point mass with linear drag.
    loop_p: float = 0.0
    loop_i: float = 0.0
    loop_d: float = 0.0
    drag: float = 0.0
    thrust_tau: float = 0.0


IDEAL = Response()  # the old first-order mock: tau 0.2 s, perfect tracking


# The profile's ``model:`` names its structure; True = the loop model (needs loop_p > 0).
MODELS = {"delay+shaping+fast+slow": False, "delay+pid+drag": True}


def _parse(doc: object, where: str) -> Response:
    if not isinstance(doc, dict) or not isinstance(doc.get("response"), dict):
        raise ValueError(f"{where}: not a response profile (needs a `response:` mapping)")
    model = doc.get("model", "delay+shaping+fast+slow")
    if model not in MODELS:
        raise ValueError(f"{where}: model {model!r} is not one of {', '.join(MODELS)}")
    values: dict[str, float] = {}
    for key, raw in doc["response"].items():
        if key not in _RANGES:
            raise ValueError(f"{where}: unknown response parameter {key!r}")
        try:
            value = float(raw)
        except (TypeError, ValueError):
            raise ValueError(f"{where}: response parameter {key} is not a number: {raw!r}") from None
        lo, hi = _RANGES[key]
        if not (math.isfinite(value) and lo <= value <= hi):
            raise ValueError(f"{where}: response parameter {key} = {value} outside {lo}-{hi}")
        values[key] = value
    if (values.get("loop_p", 0.0) > 0.0) != MODELS[model]:
        raise ValueError(f"{where}: model {model!r} does not match its parameters (the loop model needs loop_p > 0)")
    return Response(name=str(doc.get("profile", Path(where).stem)), **values)


def load_response(ref: str) -> Response:
    """A shipped profile by name or a profile file by path; ValueError with a one-line reason."""
    if ref in SHIPPED:
        text = resources.files("mock_autopilot.profiles").joinpath(SHIPPED[ref]).read_text()
        return _parse(yaml.safe_load(text), ref)
    if ref == "ideal":
        return IDEAL
    path = Path(ref)
    if not path.is_file():
        raise ValueError(f"response profile {ref!r}: no such file (shipped: {', '.join(SHIPPED)}, ideal)")
    try:
        doc = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        raise ValueError(f"{path}: cannot read profile: {str(err).splitlines()[0]}") from None
    return _parse(doc, str(path))


def default_response(firmware: str) -> Response:
    return load_response(FIRMWARE_DEFAULT.get(firmware, "px4_sih"))


def responses_for(refs: str | Sequence[str] | None, firmwares: Sequence[str]) -> list[Response]:
    """One response per vehicle: ``None`` = each firmware's default; one ref = all; else one each."""
    if refs is None:
        return [default_response(fw) for fw in firmwares]
    names = [refs] * len(firmwares) if isinstance(refs, str) else list(refs)
    if len(names) != len(firmwares):
        raise ValueError(f"response profiles: need 1 or {len(firmwares)}, got {len(names)}")
    cache: dict[str, Response] = {}
    return [cache.setdefault(n, load_response(n)) for n in names]
