"""Vehicle response profiles: the identified model of one vehicle type, as a YAML file.

A profile is what ``dgf-mav identify`` writes and what a mission (``vehicle.response``), the
predictor and the mock read. The product ships one per dialect (``px4_sih``,
``ardupilot_copter``, in ``dgf_mav/profiles/``); a mission may name one of those or give a
path to its own. Only the ``response`` block is the model; ``fit`` and ``steps_2ms`` record
how well it fitted and what the vehicle did, for people.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from dgf_mav.errors import InputError
from dgf_mav.identify.model import ResponseParams

__all__ = ["Profile", "load_profile", "dialect_profile", "SHIPPED", "write_profile"]

SHIPPED = {"px4_sih": "px4_sih.yaml", "ardupilot_copter": "ardupilot_copter.yaml"}
DIALECT_DEFAULT = {"px4": "px4_sih", "ardupilot": "ardupilot_copter"}
MODEL_NAME = "delay+shaping+fast+slow"
LOOP_MODEL_NAME = "delay+pid+drag"  # the loop model (ResponseParams.is_loop)
MODEL_NAMES = (MODEL_NAME, LOOP_MODEL_NAME)


@dataclass(frozen=True)
class Profile:
    name: str
    params: ResponseParams
    autopilot: str = ""
    fit: dict[str, Any] = field(default_factory=dict)
    steps: dict[str, Any] = field(default_factory=dict)
    source: dict[str, Any] = field(default_factory=dict)

    def to_yaml(self) -> str:
        model = LOOP_MODEL_NAME if self.params.is_loop else MODEL_NAME
        doc = {"profile": self.name, "autopilot": self.autopilot, "model": model,
               "response": self.params.as_dict(), "fit": self.fit, "steps_2ms": self.steps, "source": self.source}
        head = (f"# Velocity response of {self.name} ({self.autopilot}): see docs/response-model.md.\n"
                "# Written by `dgf-mav identify`; only the `response` block is read as the model.\n")
        return head + yaml.safe_dump(doc, sort_keys=False)


def _from_doc(doc: Any, where: str) -> Profile:
    if not isinstance(doc, dict) or not isinstance(doc.get("response"), dict):
        raise InputError(f"{where}: not a response profile (needs a `response:` mapping)")
    model = doc.get("model", MODEL_NAME)
    if model not in MODEL_NAMES:
        raise InputError(f"{where}: model {model!r} is not one of {', '.join(MODEL_NAMES)}")
    try:
        params = ResponseParams.from_dict(doc["response"])
    except (ValueError, TypeError) as err:
        raise InputError(f"{where}: {err}") from None
    if params.is_loop != (model == LOOP_MODEL_NAME):
        raise InputError(f"{where}: model {model!r} does not match its parameters "
                         f"({LOOP_MODEL_NAME!r} needs loop_p > 0, {MODEL_NAME!r} none)")
    return Profile(str(doc.get("profile", Path(where).stem)), params, str(doc.get("autopilot", "")),
                   dict(doc.get("fit") or {}), dict(doc.get("steps_2ms") or {}), dict(doc.get("source") or {}))


def load_profile(ref: str | Path) -> Profile:
    """A shipped profile by name (``px4_sih``) or a profile file by path; InputError if neither."""
    text_ref = str(ref)
    if text_ref in SHIPPED:
        text = resources.files("dgf_mav.profiles").joinpath(SHIPPED[text_ref]).read_text()
        return _from_doc(yaml.safe_load(text), f"profile {text_ref}")
    path = Path(text_ref)
    if not path.is_file():
        raise InputError(f"response profile {text_ref!r}: no such file (shipped: {', '.join(SHIPPED)})")
    try:
        doc = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        raise InputError(f"{path}: cannot read profile: {str(err).splitlines()[0]}") from None
    return _from_doc(doc, str(path))


def dialect_profile(dialect: str) -> Profile:
    """The shipped default of a dialect (PX4 for anything unknown, as the link does)."""
    return load_profile(DIALECT_DEFAULT.get(dialect, "px4_sih"))


def write_profile(profile: Profile, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(profile.to_yaml())
    return path
