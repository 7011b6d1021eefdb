"""The one base class of every error a user can cause.

A scenario with a typo, a part out of reach, a demo file recorded with another tool, an
order that breaks the task's dependencies: each stage raises its own subclass of
:class:`UserError` with a message that names the problem and the fix. The ``lfd``
command prints such a message and exits with status 2. Anything else that escapes is a
bug in lfd and shows its traceback (exit 1), never disguised as the user's mistake.
"""

from __future__ import annotations

__all__ = ["UserError", "clip", "cut", "escaped"]


class UserError(Exception):
    """Something the user can change: bad input, an impossible request, a refusal."""


def cut(value, limit: int = 60) -> str:
    """``value`` as a quoted, escaped string of at most about ``limit`` characters, for a
    message that shows what the user gave: a long value (a whole line of a file, a
    pasted blob) is cut and says how long it was, so no message echoes unbounded input."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 256:
        return f"an integer of {value.bit_length()} bits"
    plain = value if isinstance(value, (str, int, float, bool, type(None))) else str(value)
    text = repr(plain)
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(str(plain))} characters)"


def clip(text, limit: int = 60) -> str:
    """``text`` (a field name, a key) as it is, but cut after ``limit`` characters and
    with control characters escaped: for the unquoted names in a message."""
    text = str(text)
    shown = "".join(c if c.isprintable() else repr(c)[1:-1] for c in text[:limit])
    return shown if len(text) <= limit else f"{shown}... ({len(text)} characters)"


def escaped(text, keep: str = "") -> str:
    """``text`` with its control characters (but those in ``keep``) escaped, as a
    terminal, a page or a plot may show it: nothing stored can move a cursor."""
    return "".join(c if c.isprintable() or c in keep else c.encode("unicode_escape").decode("ascii")
                   for c in str(text))
