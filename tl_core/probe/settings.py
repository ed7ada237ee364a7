"""`--set KEY=VALUE` for `tl probe`: values are JSON where they parse (numbers, booleans,
null, lists), else strings; dotted keys nest (`replay_buffer_kwargs.n_steps=3`)."""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from typing import Any


class ProbeError(ValueError):
    """A target, setting or probe that `tl probe` cannot run: the message says why."""


def parse_value(raw: str) -> Any:
    lowered = raw.strip().lower()
    if lowered in ("true", "false"):
        return lowered == "true"
    if lowered in ("null", "none"):
        return None
    try:
        return json.loads(raw)
    except ValueError:
        return raw


def parse_settings(assignments: Iterable[str]) -> dict[str, Any]:
    """Nested keyword arguments from `key=value` texts; a later one wins."""
    settings: dict[str, Any] = {}
    for text in assignments:
        key, sep, raw = text.partition("=")
        parts = [part.strip() for part in key.split(".")]
        if not sep or not all(parts):
            raise ProbeError(f"--set expects KEY=VALUE (KEY may be dotted), got {text!r}")
        value = parse_value(raw.strip())
        if isinstance(value, float) and not math.isfinite(value):
            raise ProbeError(f"--set {key} must be a finite number, got {raw!r}")
        place = settings
        for part in parts[:-1]:
            inner = place.setdefault(part, {})
            if not isinstance(inner, dict):
                raise ProbeError(f"--set {key}: {part!r} is already set to a value")
            place = inner
        if isinstance(place.get(parts[-1]), dict) and not isinstance(value, dict):
            raise ProbeError(f"--set {key}: it already holds nested settings")
        place[parts[-1]] = value
    return settings


def merged(defaults: dict[str, Any], settings: dict[str, Any]) -> dict[str, Any]:
    """`defaults` with `settings` over them, nested dictionaries merged key by key."""
    result = dict(defaults)
    for key, value in settings.items():
        if isinstance(value, dict) and isinstance(result.get(key), dict):
            result[key] = merged(result[key], value)
        else:
            result[key] = value
    return result
