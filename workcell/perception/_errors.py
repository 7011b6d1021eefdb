"""What perception raises when a scene cannot be perceived."""

from __future__ import annotations

from workcell.errors import UserError

__all__ = ["PerceptionError"]


class PerceptionError(UserError):
    """The scene cannot be perceived (no table in view, ...); the message says why."""
