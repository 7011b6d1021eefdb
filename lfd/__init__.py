"""Learning from demonstration for the dual-arm assembly cell, and the ``lfd`` command."""
