"""Subcommands of this package (none yet)."""

from __future__ import annotations

import argparse

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add this package's subcommands to the CLI."""
