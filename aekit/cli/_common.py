"""Helpers shared by the subcommand modules."""

from __future__ import annotations

import argparse

from aekit.errors import NotAvailableError

FMT = argparse.ArgumentDefaultsHelpFormatter


def not_available(command: str, issue: int) -> None:
    """Raise the one-line 'not landed yet' error for ``command`` (exit code 2)."""
    raise NotAvailableError(f"'aekit {command}' is not available yet (tracked in issue {issue})")


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text}")
    return value
