"""The one base class of every error a user can cause.

A scenario with a typo, a part out of reach, a demo file recorded with another tool, an
order that breaks the task's dependencies: each stage raises its own subclass of
:class:`UserError` with a message that names the problem and the fix. The ``lfd``
command prints such a message and exits with status 2. Anything else that escapes is a
bug in lfd and shows its traceback (exit 1), never disguised as the user's mistake.
"""

from __future__ import annotations

__all__ = ["UserError"]


class UserError(Exception):
    """Something the user can change: bad input, an impossible request, a refusal."""
