"""Small validators shared by the YAML loaders: each names the field it refuses."""

from __future__ import annotations

import math
import re
from typing import Any

from models import resolve
from workcell.errors import UserError, cut
from workcell.reading import regular_file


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


_IDENTIFIER = re.compile(r"[A-Za-z][A-Za-z0-9_-]{0,63}")
IDENTIFIER_RULE = "an ASCII letter, then up to 63 ASCII letters, digits, _ or -"


def identifier(where: str, value: Any) -> str:
    """A name that a part, an obstacle or a product is known by: printable ASCII only
    (``[A-Za-z][A-Za-z0-9_-]{0,63}``), so that two names that print alike are the same
    name. A refusal names the first offending character by its code point."""
    if not isinstance(value, str) or not value:
        raise ScenarioError(f"{where}: expected a name ({IDENTIFIER_RULE}), got {cut(value)}")
    if _IDENTIFIER.fullmatch(value):
        return value
    if len(value) > 64:
        raise ScenarioError(f"{where}: {cut(value)} is {len(value)} characters long; a name is "
                            f"{IDENTIFIER_RULE} (64 at most)")
    for index, char in enumerate(value):
        allowed = char.isascii() and (char.isalpha() if index == 0 else (char.isalnum() or char in "_-"))
        if not allowed:
            shown = f" {char!r}" if char.isprintable() else ""
            raise ScenarioError(f"{where}: {cut(value)}: character {index + 1}{shown} (U+{ord(char):04X}) "
                                f"is not allowed; a name is {IDENTIFIER_RULE}")
    raise AssertionError("unreachable: a name that fails the pattern has a character that fails")


def bounded(where: str, value: Any, *, low: float, high: float, unit: str, what: str = "") -> float:
    """A finite number in [``low``, ``high``] (``unit`` for the message, ``what`` to say
    why the bound holds)."""
    value = number(where, value)
    if value <= 0 < low:
        raise ScenarioError(f"{where}: {value:g} {unit}: must be positive, at least {low:g} {unit}{what}")
    if not low <= value <= high:
        side = f"below the least, {low:g} {unit}" if value < low else f"above the most, {high:g} {unit}"
        raise ScenarioError(f"{where}: {value:g} {unit} is {side}{what}")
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


def existing_file(where: str, url: str, *, what: str = "file", missing: str = ""):
    """The file behind ``url`` (a package://lfd_models/ URL or a path), which must be a
    regular file (a named pipe, a device, a folder is refused as what it is; ``what``
    says what to give instead; ``missing``, what to do when there is no such file)."""
    if not isinstance(url, str) or not url:
        raise ScenarioError(f"{where}: expected a file path or a package://lfd_models/ URL, got {cut(url)}")
    if url.startswith("package://") and not url.startswith("package://lfd_models/"):
        raise ScenarioError(f"{where}: {cut(url, 200)}: only package://lfd_models/ URLs resolve offline; "
                            f"give a file path or a package://lfd_models/ URL")

    try:
        path = resolve(url)
        path.stat()
    except FileNotFoundError:
        raise ScenarioError(f"{where}: no such file: {cut(str(path), 200)}" + (f"; {missing}" if missing else "")) from None
    except (ValueError, OSError) as err:  # a NUL in the path, a name too long
        reason = getattr(err, "strerror", None) or "not a usable path"
        raise ScenarioError(f"{where}: {cut(url, 200)}: {reason}") from err
    try:
        return regular_file(path, what=what, error=ScenarioError)
    except ScenarioError as err:  # a folder, a named pipe, a device: said where it was named
        raise ScenarioError(f"{where}: {err}") from None
