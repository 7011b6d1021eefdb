"""What perception raises when a scene cannot be perceived."""

from __future__ import annotations

__all__ = ["PerceptionError"]


class PerceptionError(RuntimeError):
    """The scene cannot be perceived (no table in view, ...); the message says why."""
