"""Hinkley criterion: cumulative energy minus a linear trend; onset at its minimum."""

from __future__ import annotations

import numpy as np

from aekit.errors import ParameterError
from aekit.pickers._common import bad_rows, log_quality


def hinkley_pick(
    x: np.ndarray, fs: float, *, alpha: float = 5.0, edge: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Hinkley onset: argmin over k of ``cumsum(x^2)[k] - k E / (alpha n)``.

    Parameters
    ----------
    alpha : float
        Trend divisor (> 1): the trend is the mean power of the record divided by ``alpha``.
    edge : int, optional
        A minimum within ``edge`` samples of either end is rejected (default max(10, n / 100)).

    Returns
    -------
    onset, quality : ndarray
        Integer onset (the criterion has a kink, not a smooth minimum); NaN when the minimum is at
        an edge, which is what happens when the mean burst power over the record does not exceed
        (alpha - 1) times the noise power. Quality from the depth of the minimum relative to the
        record energy (0 at 1e-3, 1 at 0.3).
    """
    if not (np.isfinite(alpha) and alpha > 1):
        raise ParameterError(f"alpha: expected > 1, got {alpha!r}")
    n = x.shape[1]
    e = max(10, n // 100) if edge is None else int(edge)
    if not 0 <= e < n // 2:
        raise ParameterError(f"edge: expected 0 .. {n // 2 - 1} samples, got {edge!r}")
    energy = np.cumsum(x * x, axis=1)
    total = energy[:, -1:]
    crit = energy - np.arange(1, n + 1)[None, :] * (total / (alpha * n))
    j = np.argmin(crit, axis=1)
    depth = -crit[np.arange(x.shape[0]), j] / np.maximum(total[:, 0], 1e-300)
    bad = (j < e) | (j >= n - e) | ~(depth > 0) | bad_rows(x)
    # crit[j] is the energy up to and including sample j: the burst starts at j + 1
    onset = np.where(bad, np.nan, j + 1.0)
    quality = np.where(bad, 0.0, log_quality(depth, 1e-3, 0.3))
    return onset, quality
