"""Energy ratio and modified energy ratio (Han, Wong & Liu 2009), from cumulative sums."""

from __future__ import annotations

import numpy as np

from aekit.errors import ParameterError
from aekit.pickers._common import bad_rows, log_quality, parabolic, samples


def energy_ratio_curve(x: np.ndarray, L: int) -> tuple[np.ndarray, np.ndarray]:
    """ER(k) = sum(x[k:k+L]^2) / sum(x[k-L:k]^2) for k = L .. n - L; returns (k, ER)."""
    n = x.shape[1]
    e = np.zeros((x.shape[0], n + 1))
    np.cumsum(x * x, axis=1, out=e[:, 1:])
    k = np.arange(L, n - L + 1)
    mid = e[:, L : n + 1 - L]  # slices, not fancy indexing: views instead of copies
    after = e[:, 2 * L : n + 1] - mid
    before = mid - e[:, : n + 1 - 2 * L]
    before += 1e-12 * e[:, -1:] / n + 1e-300  # leading exact zeros must not divide by zero
    after /= before
    return k, after


def _pick(x, fs, window_s, min_ratio, modified):
    n = x.shape[1]
    L = samples(window_s, fs, "window_s", minimum=2)
    if n < 2 * L + 3:
        raise ParameterError(f"window_s: {L} samples is too long for {n}-sample records")
    if not (np.isfinite(min_ratio) and min_ratio > 1):
        raise ParameterError(f"min_ratio: expected > 1, got {min_ratio!r}")
    k, er = energy_ratio_curve(x, L)
    cf = (er * np.abs(x[:, L : L + len(k)])) ** 3 if modified else er
    j = np.argmax(cf, axis=1)
    r = np.arange(x.shape[0])
    peak = er[r, j]
    onset = k[j] + (parabolic(-cf, j) if not modified else 0.0)
    at_edge = (j == 0) | (j == len(k) - 1)
    bad = at_edge | ~(peak >= min_ratio) | bad_rows(x)
    onset = np.where(bad, np.nan, onset)
    quality = np.where(bad, 0.0, log_quality(peak / min_ratio, 1.0, 100.0))
    return onset, quality


def energy_ratio_pick(
    x: np.ndarray, fs: float, *, window_s: float = 10e-6, min_ratio: float = 2.6
) -> tuple[np.ndarray, np.ndarray]:
    """Energy-ratio onset: argmax of ER(k) (window ``window_s``, 100 samples at 10 MHz).

    Parameters
    ----------
    window_s : float
        Length L of the windows before and after k, s.
    min_ratio : float
        Minimum peak ratio accepted; white noise reaches 2.34 / 2.58 (99th / 99.9th percentile,
        L = 100, 4096 samples; measured).

    Returns
    -------
    onset, quality : ndarray
        Sub-sample onset (parabola through the peak), NaN when the peak is below ``min_ratio`` or
        on the record edge; quality 0 at ``min_ratio``, 1 at 100 times it. Biased early by a
        couple of samples: the ratio peaks where the 'after' window is all signal.
    """
    return _pick(x, fs, window_s, min_ratio, modified=False)


def modified_energy_ratio_pick(
    x: np.ndarray, fs: float, *, window_s: float = 10e-6, min_ratio: float = 2.6
) -> tuple[np.ndarray, np.ndarray]:
    """Modified energy ratio: argmax of (ER(k) |x[k]|)^3 (integer onset); see energy_ratio_pick."""
    return _pick(x, fs, window_s, min_ratio, modified=True)
