"""Shared pieces of the pickers: input checks, cumulative-sum AIC, windows, sub-sample fits."""

from __future__ import annotations

import functools

import numpy as np

from aekit.errors import ParameterError

TINY = 1e-300
_FMAX = float(np.finfo(np.float64).max)

try:  # the clip ufunc itself: np.clip's Python wrapper costs ~7 us per call, the pickers
    # make ~10 calls on small arrays per block (same function, same results)
    from numpy._core.umath import clip as _clip_ufunc
except ImportError:  # pragma: no cover - other numpy layouts
    _clip_ufunc = np.clip


def clip(x: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """``np.clip(x, lo, hi)`` without the wrapper overhead (same ufunc, same results)."""
    return _clip_ufunc(x, lo, hi)


def nan_to_num(x: np.ndarray, nan: float = 0.0) -> np.ndarray:
    """``np.nan_to_num(x, nan=nan)`` for float arrays: NaN -> nan, +-inf -> +-max float.

    Two ufunc calls instead of np.nan_to_num's ~15 us of Python (small arrays, per block).
    """
    return _clip_ufunc(np.where(np.isnan(x), nan, x), -_FMAX, _FMAX)


def as_records(data: object, fs: float, *, min_samples: int = 16) -> tuple[np.ndarray, bool]:
    """Return ``data`` as a C-contiguous float64 (records x samples) array and whether it was 1-D.

    Raises
    ------
    ParameterError
        Not numeric, not 1-D/2-D, fewer than ``min_samples`` samples, or a bad ``fs``.
    """
    try:
        fs_ok = bool(np.isfinite(fs) and fs > 0)
    except TypeError:
        fs_ok = False
    if not fs_ok:
        raise ParameterError(f"fs: expected a positive sampling rate in Hz, got {fs!r}")
    try:
        x = np.asarray(data, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"data: not a numeric array ({exc})") from None
    if x.ndim not in (1, 2):
        raise ParameterError(f"data: expected 1-D (one record) or 2-D (records x samples), "
                             f"got shape {x.shape}")
    one = x.ndim == 1
    x = np.ascontiguousarray(x[None, :] if one else x)
    if x.shape[1] < min_samples:
        raise ParameterError(f"data: {x.shape[1]} samples per record, need >= {min_samples}")
    return x, one


def samples(seconds: float, fs: float, name: str, *, minimum: int = 1) -> int:
    """Convert a window length in seconds to samples (>= minimum)."""
    if not (np.isfinite(seconds) and seconds > 0):
        raise ParameterError(f"{name}: expected a positive duration in s, got {seconds!r}")
    return max(round(seconds * fs), minimum)


def bad_rows(x: np.ndarray) -> np.ndarray:
    """Rows with a non-finite sample or no variation (no onset can be picked there)."""
    with np.errstate(over="ignore", invalid="ignore"):
        finite = np.isfinite(x.sum(axis=1))  # NaN or inf anywhere makes the sum non-finite
    flat = x.max(axis=1) == x.min(axis=1)
    return ~finite | flat


def aic_parts(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Maeda's AIC for every split from cumulative sums (O(n)), with the two segment variances.

    ``AIC[:, j]`` is for the split k = j + 1: ``k log var(x[:k]) + (n - k - 1) log var(x[k:])``
    (k = 1 .. n - 1), so the onset (first sample of the second segment) is ``argmin + 1``.
    Means are removed first so that the one-pass variances do not cancel catastrophically.
    Returns (AIC, var before, var after), each (records, n - 1); in-place arithmetic keeps the
    number of temporaries small (this is the inner loop of the AIC and two-step pickers).
    """
    n = x.shape[1]
    xc = x - x.mean(axis=1, keepdims=True)
    c1 = np.cumsum(xc, axis=1)
    np.multiply(xc, xc, out=xc)
    c2 = np.cumsum(xc, axis=1)
    k = np.arange(1, n, dtype=np.float64)
    ik, ir = 1.0 / k, 1.0 / (n - k)
    s1, s2 = c1[:, :-1], c2[:, :-1]
    m1 = s1 * ik
    v1 = s2 * ik
    v1 -= m1 * m1
    m2 = c1[:, -1:] - s1
    m2 *= ir
    v2 = c2[:, -1:] - s2
    v2 *= ir
    v2 -= m2 * m2
    floor = 1e-24 * (c2[:, -1:] / n) + TINY  # a segment of exact zeros must not give -inf
    np.maximum(v1, floor, out=v1)
    np.maximum(v2, floor, out=v2)
    curve = np.log(v1)
    curve *= k
    lv2 = np.log(v2)
    lv2 *= n - k - 1
    curve += lv2
    return curve, v1, v2


def aic_curve(x: np.ndarray) -> np.ndarray:
    """Maeda's AIC for every split (see :func:`aic_parts`); onset = argmin + 1.

    The same operations in the same order as :func:`aic_parts` (bit-identical curve), but
    written into the cumulative-sum buffers: 4 full-size arrays instead of 11, which matters
    in the two-step picker's windowed AIC (one call per block of records). The work is done
    on the transposed (samples x records) layout: a prefix sum along a row is a sequential
    chain (~3 ns per sample), down the columns it runs over all records at once; each prefix
    sum still adds the same numbers in the same order, so the curve is the same bit for bit
    (the means are taken row-wise first, as aic_parts does). Returns a (records, n - 1)
    view of a Fortran-ordered array.
    """
    m, n = x.shape
    # np.mean's own two steps (its sum, then division by the count), without its wrapper
    mean = np.add.reduce(x, axis=1, keepdims=True)
    mean /= n
    xc = np.empty((n, m))
    np.subtract(x.T, mean.T, out=xc)
    c1 = np.cumsum(xc, axis=0)
    np.multiply(xc, xc, out=xc)
    c2 = np.cumsum(xc, axis=0, out=xc)
    k, ik, ir, kr = _split_weights(n)
    s1, s2 = c1[:-1], c2[:-1]  # views; the last rows (totals) stay untouched
    m2 = c1[-1:] - s1
    m2 *= ir
    v2 = c2[-1:] - s2
    v2 *= ir
    m1 = np.multiply(s1, ik, out=s1)
    v1 = np.multiply(s2, ik, out=s2)
    v1 -= np.multiply(m1, m1, out=m1)
    v2 -= np.multiply(m2, m2, out=m2)
    floor = 1e-24 * (c2[-1:] / n) + TINY  # a segment of exact zeros must not give -inf
    np.maximum(v1, floor, out=v1)
    np.maximum(v2, floor, out=v2)
    curve = np.log(v1, out=v1)
    curve *= k
    lv2 = np.log(v2, out=v2)
    lv2 *= kr
    curve += lv2
    return curve.T


@functools.lru_cache(maxsize=64)
def _split_weights(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """k, 1/k, 1/(n-k) and n-k-1 as (n-1, 1) columns for the splits k = 1 .. n-1 (read-only)."""
    k = np.arange(1, n, dtype=np.float64)[:, None]
    out = (k, 1.0 / k, 1.0 / (n - k), n - k - 1)
    for a in out:
        a.flags.writeable = False
    return out


def parabolic(curve: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Vertex offset in (-0.5, 0.5) of the parabola through curve[j-1], curve[j], curve[j+1]."""
    r = np.arange(curve.shape[0])
    jm = clip(j - 1, 0, curve.shape[1] - 1)
    jp = clip(j + 1, 0, curve.shape[1] - 1)
    a, b, c = curve[r, jm], curve[r, j], curve[r, jp]
    den = a - 2.0 * b + c
    with np.errstate(invalid="ignore", divide="ignore"):
        off = np.where(np.isfinite(den) & (den > 0), 0.5 * (a - c) / den, 0.0)
    return clip(nan_to_num(off), -0.5, 0.5)


def windows(x: np.ndarray, start: np.ndarray, width: int) -> np.ndarray:
    """Rows ``x[i, start[i] : start[i] + width]`` (indices clipped into the record)."""
    idx = start.astype(np.int64)[:, None] + np.arange(width)[None, :]
    return np.take_along_axis(x, clip(idx, 0, x.shape[1] - 1), axis=1)


def first_crossing(cf: np.ndarray, level: np.ndarray | float, start: int = 0) -> np.ndarray:
    """Sub-sample index where ``cf`` first reaches ``level`` at or after ``start`` (NaN if never).

    Linear interpolation between the last sample below and the first at or above the level.
    """
    level = np.broadcast_to(np.asarray(level, dtype=np.float64), (cf.shape[0],))[:, None]
    above = cf[:, start:] >= level
    hit = above.any(axis=1)
    i = np.argmax(above, axis=1) + start
    r = np.arange(cf.shape[0])
    prev = cf[r, np.maximum(i - 1, 0)]
    cur = cf[r, i]
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.where(cur > prev, (level[:, 0] - prev) / (cur - prev), 1.0)
    out = i - 1 + clip(frac, 0.0, 1.0)
    # a crossing at the very first searched sample has no sample below it: onset not seen
    out = np.where(hit & (i > max(start, 0)) & (above[:, 0] == 0), out, np.nan)
    return out


def log_quality(value: np.ndarray, low: float, high: float) -> np.ndarray:
    """Quality in [0, 1]: 0 at ``low``, 1 at ``high``, logarithmic in between."""
    with np.errstate(invalid="ignore", divide="ignore"):
        q = np.log(np.maximum(value, TINY) / low) / np.log(high / low)
    return clip(nan_to_num(q, nan=0.0), 0.0, 1.0)
