"""Small validators shared by the YAML loaders: each names the field it refuses."""

from __future__ import annotations

import math
from typing import Any

from workcell.errors import UserError, cut


class ScenarioError(UserError):
    """A scenario or model file that cannot be used; the message names field and fix."""


def check_keys(where: str, data: Any, required: set[str], optional: set[str]) -> dict:
    if data is None:
        raise ScenarioError(f"{where}: is empty; expected a mapping of keys to values")
    if not isinstance(data, dict):
        raise ScenarioError(f"{where}: expected a mapping, got {type(data).__name__}")
    unknown = sorted(set(data) - required - optional, key=str)
    if unknown:
        known = ", ".join(sorted(required | optional))
        raise ScenarioError(f"{where}: unknown key {cut(unknown[0])} (known keys: {known})")
    missing = sorted(required - set(data))
    if missing:
        raise ScenarioError(f"{where}: missing key {missing[0]!r}")
    return data


def number(where: str, value: Any, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{where}: expected a number, got {cut(value)}")
    try:
        value = float(value)
    except OverflowError:
        raise ScenarioError(f"{where}: {cut(value)} is too large for a number") from None
    if not math.isfinite(value):
        raise ScenarioError(f"{where}: must be a finite number, got {value}")
    if positive and value <= 0:
        raise ScenarioError(f"{where}: must be positive, got {value:g}")
    return value


def vector(where: str, value: Any, length: int, *, positive: bool = False) -> tuple:
    if not isinstance(value, (list, tuple)) or len(value) != length:
        raise ScenarioError(f"{where}: expected a list of {length} numbers, got {cut(value)}")
    return tuple(number(f"{where}[{i}]", v, positive=positive) for i, v in enumerate(value))


def integer(where: str, value: Any, *, minimum: int | None = None, maximum: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ScenarioError(f"{where}: expected an integer, got {cut(value)}")
    if minimum is not None and value < minimum:
        raise ScenarioError(f"{where}: must be at least {minimum}, got {cut(value)}")
    if maximum is not None and value > maximum:
        raise ScenarioError(f"{where}: must be at most {maximum}, got {cut(value)}")
    return value


def name(where: str, value: Any, *, limit: int = 64) -> str:
    """A name: a non-empty string of printable characters, at most ``limit`` long."""
    if not isinstance(value, str) or not value.strip():
        raise ScenarioError(f"{where}: expected a non-empty name, got {cut(value)}")
    if len(value) > limit or not value.isprintable():
        raise ScenarioError(f"{where}: {cut(value)}: a name is at most {limit} printable characters")
    return value


def sequence(where: str, value: Any) -> list:
    """A list (YAML sequence); ``None`` (the key left empty) is an empty one."""
    if value is None:
        return []
    if not isinstance(value, list):
        raise ScenarioError(f"{where}: expected a list, got {type(value).__name__}")
    return value


def boolean(where: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ScenarioError(f"{where}: expected true or false, got {cut(value)}")
    return value


def existing_file(where: str, url: str):
    """The file behind ``url`` (a package://lfd_models/ URL or a path), which must exist."""
    from models import resolve

    if not isinstance(url, str) or not url:
        raise ScenarioError(f"{where}: expected a file path or a package://lfd_models/ URL, got {cut(url)}")
    if url.startswith("package://") and not url.startswith("package://lfd_models/"):
        raise ScenarioError(f"{where}: {cut(url, 200)}: only package://lfd_models/ URLs resolve offline; "
                            f"give a file path or a package://lfd_models/ URL")
    try:
        path = resolve(url)
        found = path.is_file()
    except (ValueError, OSError) as err:  # a NUL in the path, a name too long
        reason = getattr(err, "strerror", None) or "not a usable path"
        raise ScenarioError(f"{where}: {cut(url, 200)}: {reason}") from err
    if not found:
        raise ScenarioError(f"{where}: no such file: {cut(str(path), 200)}")
    return path
