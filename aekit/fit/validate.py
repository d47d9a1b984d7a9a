"""Input validation for the power-law fits: refuse bad data loudly, or drop it and say so.

A power law lives on positive finite numbers. NaN, +-inf, zero and negative values raise a
:class:`FitError` that counts them, unless ``drop_invalid=True``: then they are removed and
the count is stated in the result (``n_dropped``, ``filter_note``). Nothing is clamped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aekit.errors import FitError, ParameterError


@dataclass(frozen=True)
class Clean:
    """Validated data: sorted positive finite values and what was removed."""

    x: np.ndarray
    n_dropped: int
    note: str


def clean_data(x, *, discrete: bool, drop_invalid: bool = False, name: str = "x") -> Clean:
    """Check and sort the data.

    Parameters
    ----------
    x : array-like
        The values (any shape; flattened).
    discrete : bool
        The values must then be integers.
    drop_invalid : bool
        Drop NaN, inf and non-positive values (counted) instead of raising.
    name : str
        Name used in messages (e.g. the table column).

    Raises
    ------
    FitError
        Empty input, non-numeric, invalid values (unless dropped), non-integers for a
        discrete fit, fewer than two valid values.
    """
    try:
        a = np.asarray(x, dtype=float).ravel()
    except (TypeError, ValueError) as exc:
        raise FitError(f"{name}: not numeric data ({exc})") from None
    if a.size == 0:
        raise FitError(f"{name}: no data (empty input)")
    n_nan = int(np.isnan(a).sum())
    n_inf = int(np.isinf(a).sum())
    finite = np.isfinite(a)
    n_nonpos = int((finite & (a <= 0)).sum())
    bad = n_nan + n_inf + n_nonpos
    note = ""
    if bad:
        parts = [f"{c} {what}" for c, what in
                 ((n_nan, "NaN"), (n_inf, "infinite"), (n_nonpos, "zero or negative")) if c]
        desc = ", ".join(parts)
        if not drop_invalid:
            raise FitError(
                f"{name}: {desc} value(s) among {a.size}; a power law needs finite positive "
                "data (drop them explicitly, e.g. drop_invalid=True / --drop-invalid)"
            )
        a = a[finite & (a > 0)]
        note = f"dropped {bad} of {bad + a.size} values ({desc})"
    if discrete:
        nonint = a != np.round(a)
        if nonint.any():
            raise FitError(
                f"{name}: {int(nonint.sum())} non-integer value(s) (e.g. {a[nonint][0]:g}) in "
                "a discrete fit; drop --discrete for continuous data"
            )
    if a.size < 2:
        raise FitError(f"{name}: {a.size} valid value(s); a fit needs at least 2")
    return Clean(np.sort(a), bad if drop_invalid else 0, note)


def check_bound(value, name: str, *, discrete: bool) -> float:
    """A numeric xmin/xmax: positive, finite (xmax may be inf), integer for discrete fits."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name}: expected a number, 'auto' or None, got {value!r}") from None
    if np.isnan(v) or v <= 0:
        raise ParameterError(f"{name}: must be > 0, got {value!r}")
    if discrete and np.isfinite(v) and v != round(v):
        raise ParameterError(f"{name}: must be an integer for a discrete fit, got {value!r}")
    return v
