"""A command's body as the cell thread may take it: JSON of bounded depth, an object of
known keys with values of exact types and bounded size.

Each command names its arguments (:data:`ARGUMENTS`): a key it does not know, a value of
another type (``true`` where a whole number belongs: JSON's booleans are not numbers
here), a number out of range or a string too long is refused with a reason, so what
reaches the cell thread is what it can do.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Literal

from workcell.errors import clip, cut

__all__ = ["ARGUMENTS", "CommandError", "MAX_DEPTH", "parse_arguments"]

MAX_DEPTH = 4  # a command's body is a flat object; a little room for nesting, no more
MAX_ID = 2**62  # a database id fits SQLite's integer
MAX_TEXT = 1000  # characters of an order or a comment (the comment's own rule is stricter)


class CommandError(ValueError):
    """A command's body the station does not take; the message says why."""


FieldKind = Literal["id", "text", "bool"]


@dataclass(frozen=True)
class _Field:
    kind: FieldKind
    required: bool = False
    nullable: bool = False


ARGUMENTS = {
    "order": {"sequence_id": _Field("id", nullable=True), "order": _Field("text")},
    "execute": {"hidden_space_clear": _Field("bool")},
    "continue": {},
    "stop": {},
    "feedback": {"positive": _Field("bool", required=True), "comment": _Field("text")},
    "new_run": {},
    "come_back": {},
    "plan_rest": {},
    "end_run": {},
}


def parse_arguments(name: str, body: bytes) -> dict:
    """The arguments of command ``name`` from its request body (empty: none).

    Raises
    ------
    CommandError
        When the body is not JSON, nests too deep, is not an object, or an argument is
        unknown, missing or of another type or size than the command takes.
    """
    arguments = _json_object(body)
    fields = ARGUMENTS[name]
    for key in arguments:
        if key not in fields:
            takes = ", ".join(fields) or "no arguments"
            raise CommandError(f"{name}: unknown argument {cut(key)} (it takes {takes})")
    for key, field in fields.items():
        if key not in arguments:
            if field.required:
                raise CommandError(f"{name}: give {key}")
            continue
        _check(name, key, field, arguments[key])
    return arguments


def _json_object(body: bytes) -> dict:
    if not body.strip():
        return {}
    try:
        text = body.decode("utf-8")
    except UnicodeDecodeError:
        raise CommandError("the request is not JSON (not UTF-8 text)") from None
    if _depth(text) > MAX_DEPTH:
        raise CommandError(f"the request nests deeper than {MAX_DEPTH} levels: a command is a flat JSON object")
    try:
        value = json.loads(text, parse_constant=_no_constant)
    except (ValueError, RecursionError) as err:  # int() past Python's digit limit is a ValueError too
        raise CommandError(f"the request is not JSON ({clip(err, 120)})") from None
    if not isinstance(value, dict):
        raise CommandError("the request must be a JSON object, like {\"sequence_id\": 1}")
    return value


def _no_constant(name: str):
    raise ValueError(f"{name} is not a number a command takes")


def _depth(text: str) -> int:
    """How deep ``text``'s brackets nest outside strings (linear, no recursion)."""
    depth = deepest = 0
    in_string = escaped = False
    for char in text:
        if in_string:
            if escaped:
                escaped = False
            elif char == "\\":
                escaped = True
            elif char == '"':
                in_string = False
        elif char == '"':
            in_string = True
        elif char in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif char in "]}":
            depth -= 1
    return deepest


def _check(name: str, key: str, field: _Field, value) -> None:
    if value is None and field.nullable:
        return
    if field.kind == "id":
        if type(value) is not int:  # bool is a subclass of int; a float (1.0, 1e400) is no id
            raise CommandError(f"{name}: {key} must be a whole number (an order's number), got {_kind(value)}")
        if not 1 <= value <= MAX_ID:
            raise CommandError(f"{name}: {key} must be an order's number, from 1 to {MAX_ID} (got {cut(value)})")
    elif field.kind == "text":
        if not isinstance(value, str):
            raise CommandError(f"{name}: {key} must be text, got {_kind(value)}")
        if len(value) > MAX_TEXT:
            raise CommandError(f"{name}: {key} is {len(value)} characters long; at most {MAX_TEXT}")
    elif field.kind == "bool" and not isinstance(value, bool):
        raise CommandError(f"{name}: {key} must be true or false, got {_kind(value)}")


def _kind(value) -> str:
    names = {bool: "true/false", int: "a whole number", float: "a decimal number", str: "text", list: "a list",
             dict: "an object", type(None): "null"}
    return names.get(type(value), type(value).__name__)
