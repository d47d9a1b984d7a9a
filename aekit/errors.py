"""Exceptions of aekit: one hierarchy shared with :mod:`cdm` (see :mod:`cdm.errors`).

Every message is a single line naming the file, record, channel or argument and what is
wrong with it. The CLI turns any :class:`AekitError` into that line on stderr and exit 2.
"""

from __future__ import annotations

from cdm.errors import AekitError, NumericalError, ParameterError

__all__ = [
    "AekitError",
    "FitError",
    "InputError",
    "NotAvailableError",
    "NumericalError",
    "OutputError",
    "ParameterError",
]


class InputError(AekitError):
    """An input file or table is missing, empty, truncated, malformed or lacks columns."""


class FitError(AekitError):
    """A fit cannot be made on this data (too few points, all equal, empty range, ...)."""


class OutputError(AekitError):
    """An output cannot be written (unwritable directory, path outside OUTDIR, disk budget)."""


class NotAvailableError(AekitError):
    """A capability of the interface that has not landed yet."""
