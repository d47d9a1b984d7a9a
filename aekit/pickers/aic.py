"""Maeda's AIC picker on the whole record, O(n) from cumulative sums, edges excluded."""

from __future__ import annotations

import numpy as np

from aekit.errors import ParameterError
from aekit.pickers._common import aic_parts, bad_rows, log_quality, parabolic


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
    curve, v1, v2 = aic_parts(x)
    search = curve[:, e - 1 : n - 1 - e]
    j = np.argmin(search, axis=1) + (e - 1)
    rows = np.arange(x.shape[0])
    onset = j + 1 + parabolic(curve, j)
    # gain: AIC of 'no change' minus the minimum (twice a log-likelihood ratio, >= 0)
    var_all = np.var(x, axis=1)
    gain = (n - 1) * np.log(np.maximum(var_all, 1e-300)) - curve[rows, j]
    at_edge = (j <= e - 1) | (j >= n - 2 - e)
    # the segment after the split must be the louder one: an onset, not the end of a burst
    # that began before the record
    bad = at_edge | ~(gain >= g0) | ~(v2[rows, j] > v1[rows, j]) | bad_rows(x)
    onset[bad] = np.nan
    quality = np.where(bad, 0.0, log_quality(gain / g0, 1.0, 100.0))
    return onset, quality
