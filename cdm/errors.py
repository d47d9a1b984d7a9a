"""The project's exception hierarchy, rooted here because ``cdm`` is the bottom layer.

``cdm`` never imports ``aekit``; ``aekit.errors`` re-exports these classes and adds the
signal-chain ones, so there is one hierarchy::

    AekitError
    ├── ParameterError   (also ValueError)   a parameter or argument is invalid
    ├── NumericalError   (also ArithmeticError) overflow, non-convergence, empty tail
    ├── InputError       (aekit)  a file or table is missing, malformed or unusable
    ├── FitError         (aekit)  a statistical fit cannot be made on this data
    ├── OutputError      (aekit)  an output cannot be written
    └── NotAvailableError (aekit) a capability that has not landed yet
"""

from __future__ import annotations


class AekitError(Exception):
    """Root of every error raised on purpose by ``aekit`` and ``cdm``.

    The message is one line that names the file, argument or parameter and says what is
    wrong; the CLI prints it as is and exits with code 2.
    """


class ParameterError(AekitError, ValueError):
    """A parameter or argument value is invalid (the message names it)."""


class NumericalError(AekitError, ArithmeticError):
    """A computation cannot give a trustworthy number (overflow, no convergence, empty set)."""
