"""One time base for a batch: drop the few inputs whose times lie years away from the rest.

A corrupted header date (a flipped year bit, a recorder clock reset to 1970) puts one file's
hits decades away from the others. Merged as they are, the activity table of the batch would
need ~1e8 windows; refusing the whole batch for it would lose the work on every good file.
:func:`split_time_base` keeps the largest group of inputs whose times fit in one activity span
(``MAX_WINDOWS`` windows) and names the others, which the batch lists in failures.csv. When no
group holds a strict majority of the inputs (two files, two time bases) it cannot tell which
one is wrong and raises :class:`~aekit.errors.InputError` naming both ends.

Times are integer nanoseconds throughout (spans of decades at 1 ns resolution fit in int64).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from aekit.errors import InputError

__all__ = ["TimeBaseSplit", "extent_ns", "iso_ns", "split_time_base"]

_INT64_MAX = np.iinfo(np.int64).max
_CHUNK = 1024  # anchors per block of the O(n^2) group count (only run when the span is too wide)


@dataclass(frozen=True)
class TimeBaseSplit:
    """Result of :func:`split_time_base`.

    Attributes
    ----------
    keep : ndarray of bool
        One flag per input: inside the kept time base.
    lo_ns, hi_ns : int
        Span of the kept inputs (ns since 1970; 0 and 0 when no input has times).
    """

    keep: np.ndarray
    lo_ns: int
    hi_ns: int


def extent_ns(onset_ns: np.ndarray, t0_ns: int | None) -> tuple[int, int] | None:
    """Span (ns) an input adds to the activity table: from its start to its last hit.

    The batch's windows start at the earliest input start, so a far-off start time counts
    even for a file without hits. None when the input has neither a start nor hits.
    """
    times = np.asarray(onset_ns, dtype=np.int64)
    if times.size == 0:
        return None if t0_ns is None else (int(t0_ns), int(t0_ns))
    lo, hi = int(times.min()), int(times.max())
    if t0_ns is not None:
        lo = min(lo, int(t0_ns))
    return lo, hi


def iso_ns(ns: int) -> str:
    """ISO date-time (to the second) of integer ns since 1970, for messages."""
    try:
        return str(np.datetime64(int(ns), "ns"))[:19]
    except (OverflowError, ValueError):
        return f"{ns} ns"


def split_time_base(
    extents: Sequence[tuple[int, int] | None],
    max_span_s: float,
    names: Sequence[str] | None = None,
) -> TimeBaseSplit:
    """Largest group of inputs whose times fit in ``max_span_s``; the rest are outliers.

    Parameters
    ----------
    extents : sequence of (lo_ns, hi_ns) or None
        Per input, the span of its times in integer ns (see :func:`extent_ns`); None for an
        input without times (always kept).
    max_span_s : float
        Longest span the kept inputs may cover, s (the batch uses MAX_WINDOWS x window).
    names : sequence of str, optional
        Input names for the error message.

    Returns
    -------
    TimeBaseSplit

    Raises
    ------
    InputError
        The inputs' times span more than ``max_span_s`` and no group within that span holds
        a strict majority of the inputs that have times.
    """
    n = len(extents)
    has = np.array([e is not None for e in extents], dtype=bool)
    keep = np.ones(n, dtype=bool)
    if not has.any():
        return TimeBaseSplit(keep, 0, 0)
    lo = np.array([e[0] if e is not None else 0 for e in extents], dtype=np.int64)
    hi = np.array([e[1] if e is not None else 0 for e in extents], dtype=np.int64)
    span_ns = _INT64_MAX if max_span_s * 1e9 >= _INT64_MAX else int(max_span_s * 1e9)
    idx = np.flatnonzero(has)
    lo_h, hi_h = lo[idx], hi[idx]
    # Python ints: hi - lo of dates centuries apart would overflow int64
    if int(hi_h.max()) - int(lo_h.min()) <= span_ns:
        return TimeBaseSplit(keep, int(lo_h.min()), int(hi_h.max()))
    # an input fits a group anchored at start a when a <= lo and hi <= a + span; the best
    # anchor is one of the inputs' own starts
    top = np.minimum(lo_h, _INT64_MAX - span_ns) + span_ns
    counts = np.empty(idx.size, dtype=np.int64)
    for c0 in range(0, idx.size, _CHUNK):
        a, b = lo_h[c0:c0 + _CHUNK, None], top[c0:c0 + _CHUNK, None]
        counts[c0:c0 + _CHUNK] = ((lo_h[None, :] >= a) & (hi_h[None, :] <= b)).sum(axis=1)
    best = int(np.argmax(counts))  # first of equal counts: the earliest such group
    if 2 * int(counts[best]) <= idx.size:
        first, last = int(np.argmin(lo_h)), int(np.argmax(hi_h))
        label = (lambda i: names[idx[i]]) if names is not None else (lambda i: f"input {idx[i]}")
        gap_s = (int(hi_h[last]) - int(lo_h[first])) / 1e9
        raise InputError(
            f"inputs: no time base holds most of the inputs: {label(first)} starts "
            f"{iso_ns(lo_h[first])}, {label(last)} ends {iso_ns(hi_h[last])}, {gap_s:.3g} s apart "
            f"(> {max_span_s:.3g} s); do the files share one time base? (a .tradb without "
            "absolute start counts from 1970)"
        )
    inside = (lo_h >= lo_h[best]) & (hi_h <= top[best])
    keep[idx[~inside]] = False
    return TimeBaseSplit(keep, int(lo_h[inside].min()), int(hi_h[inside].max()))
