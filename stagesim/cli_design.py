"""``stagesim design sweep|optimize``: the designer's workflow (argument parsing only)."""

from __future__ import annotations

__all__ = ["register"]


def register(sub) -> None:
    """Add the ``design`` command to the CLI's subparsers `sub` (filled in by the design-sweep work)."""
