"""Maeda's AIC picker on the whole record, O(n) from cumulative sums, edges excluded."""

from __future__ import annotations

import numpy as np

from aekit.errors import ParameterError
from aekit.pickers._common import aic_curve, bad_rows, log_quality, parabolic


def aic_gain(curve: np.ndarray, j: np.ndarray, n: int, x: np.ndarray) -> np.ndarray:
    """AIC of 'no change' minus the AIC at the pick: twice a log-likelihood-ratio, >= 0."""
    xc = x - x.mean(axis=1, keepdims=True)
    v = np.maximum(np.mean(xc * xc, axis=1), 1e-300)
    return (n - 1) * np.log(v) - curve[np.arange(curve.shape[0]), j]


def louder_after(x: np.ndarray, k: np.ndarray) -> np.ndarray:
    """True where the mean power of x[k:] exceeds that of x[:k] (an onset, not a burst's end)."""
    xc = x - x.mean(axis=1, keepdims=True)
    c2 = np.cumsum(xc * xc, axis=1)
    n = x.shape[1]
    before = c2[np.arange(x.shape[0]), k - 1] / k
    after = (c2[:, -1] - c2[np.arange(x.shape[0]), k - 1]) / (n - k)
    return after > before


def aic_pick(
    x: np.ndarray, fs: float, *, edge: int | None = None, min_gain: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """AIC onset: argmin over k of k log var(x[:k]) + (n - k - 1) log var(x[k:]).

    Parameters
    ----------
    edge : int, optional
        Splits closer than ``edge`` samples to either end are not searched: a segment of a few
        samples has a near-zero variance and would win the argmin (default max(10, n / 100)).
    min_gain : float, optional
        Minimum AIC gain (no-change AIC minus the minimum) to accept a pick; default
        ``2 ln n + 4``, what white noise reaches at the 99.9th percentile (measured: 20.2 at
        n = 4096; 99th percentile 17.3).

    Returns
    -------
    onset, quality : ndarray
        Sub-sample onset (parabola through the minimum), NaN when the minimum sits on the
        excluded edge, the gain is too small, or the record is quieter after the split than
        before (the global minimum is then the end of a burst that began before the record);
        quality from the gain (0 at ``min_gain``, 1 at 100 times it).
    """
    n = x.shape[1]
    e = max(10, n // 100) if edge is None else int(edge)
    if not 1 <= e < n // 2 - 1:
        raise ParameterError(f"edge: expected 1 .. {n // 2 - 2} samples, got {edge!r}")
    g0 = 2.0 * np.log(n) + 4.0 if min_gain is None else float(min_gain)
    curve = aic_curve(x)
    search = curve.copy()
    search[:, : e - 1] = np.inf
    search[:, n - 1 - e :] = np.inf
    j = np.argmin(search, axis=1)
    onset = j + 1 + parabolic(curve, j)
    gain = aic_gain(curve, j, n, x)
    at_edge = (j <= e - 1) | (j >= n - 2 - e)
    bad = at_edge | ~(gain >= g0) | ~louder_after(x, j + 1) | bad_rows(x)
    onset[bad] = np.nan
    quality = np.where(bad, 0.0, log_quality(gain / g0, 1.0, 100.0))
    return onset, quality
