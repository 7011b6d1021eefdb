"""Small validators shared by the YAML loaders: each names the field it refuses."""

from __future__ import annotations

import math
from typing import Any

from workcell.errors import UserError


class ScenarioError(UserError):
    """A scenario or model file that cannot be used; the message names field and fix."""


def check_keys(where: str, data: Any, required: set[str], optional: set[str]) -> dict:
    if not isinstance(data, dict):
        raise ScenarioError(f"{where}: expected a mapping, got {type(data).__name__}")
    unknown = sorted(set(data) - required - optional)
    if unknown:
        known = ", ".join(sorted(required | optional))
        raise ScenarioError(f"{where}: unknown key {unknown[0]!r} (known keys: {known})")
    missing = sorted(required - set(data))
    if missing:
        raise ScenarioError(f"{where}: missing key {missing[0]!r}")
    return data


def number(where: str, value: Any, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{where}: expected a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ScenarioError(f"{where}: must be a finite number, got {value}")
    if positive and value <= 0:
        raise ScenarioError(f"{where}: must be positive, got {value:g}")
    return value


def vector(where: str, value: Any, length: int, *, positive: bool = False) -> tuple:
    if not isinstance(value, (list, tuple)) or len(value) != length:
        raise ScenarioError(f"{where}: expected a list of {length} numbers, got {value!r}")
    return tuple(number(f"{where}[{i}]", v, positive=positive) for i, v in enumerate(value))


def integer(where: str, value: Any, *, minimum: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ScenarioError(f"{where}: expected an integer, got {value!r}")
    if minimum is not None and value < minimum:
        raise ScenarioError(f"{where}: must be at least {minimum}, got {value}")
    return value


def boolean(where: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ScenarioError(f"{where}: expected true or false, got {value!r}")
    return value


def existing_file(where: str, url: str):
    """The file behind ``url`` (a package://lfd_models/ URL or a path), which must exist."""
    from models import resolve

    try:
        path = resolve(url)
    except ValueError as err:
        raise ScenarioError(f"{where}: {err}") from err
    if not path.is_file():
        raise ScenarioError(f"{where}: no such file: {path}")
    return path
