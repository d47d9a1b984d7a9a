"""b-value of integer-dB amplitudes (AE practice), with the bin convention made explicit.

With ``A_dB = 20 log10(A / 1 uV)`` and magnitude ``M = A_dB / 20``, a density
``D(A) ~ A^-delta`` gives ``N(>= M) ~ 10^(-b M)`` with ``b = delta - 1`` exactly.

Recorded amplitudes are binned. ``convention`` says what a recorded value d means:
"floor" (the true amplitude lies in ``[d, d + bin_width)``, what integer truncation of the
recorder does) or "round" (``[d - w/2, d + w/2)``). Above the acquisition threshold the
true amplitude is exponential in dB, so each recorded value is a *cell* of a truncated
exponential, ``[max(cell_low, threshold), cell_high)``. The exact maximum-likelihood b
follows from the cell probabilities (a 1-D root of the score); for floor bins with the
threshold on a bin edge it reduces to Bender's (1983) formula
``b = log10(1 + w/(mean - threshold)) / (w/20)``. Applying the half-bin corrected Aki-Utsu
formula to the wrong convention is the classic -5.4 % bias (tested).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy import optimize, stats

from aekit.errors import FitError, ParameterError

_LN10_20 = math.log(10.0) / 20.0  # lambda (per dB) = b * ln(10) / 20


@dataclass(frozen=True)
class BValueFit:
    """b-value fit of binned dB amplitudes (``delta = b + 1`` is the amplitude exponent)."""

    b: float
    sigma: float
    ci_low: float
    ci_high: float
    ci_level: float
    delta: float
    n: int
    n_below: int
    threshold_db: float
    bin_width: float
    convention: str
    method: str

    @property
    def ci(self) -> tuple[float, float]:
        return (self.ci_low, self.ci_high)

    def to_dict(self) -> dict:
        return asdict(self)

    def summary(self) -> str:
        return (
            f"b = {self.b:.4f} +- {self.sigma:.4f} (delta = b + 1 = {self.delta:.4f}) from "
            f"{self.n} amplitudes >= {self.threshold_db:g} dB, {self.convention} bins of "
            f"{self.bin_width:g} dB."
        )


def b_value(
    db,
    *,
    threshold_db: float,
    bin_width: float = 1.0,
    convention: str = "floor",
    ci_level: float = 0.68,
) -> BValueFit:
    """Exact binned maximum-likelihood b-value of dB amplitudes above a threshold.

    Parameters
    ----------
    db : array-like
        Recorded amplitudes in dB_AE (multiples of ``bin_width``).
    threshold_db : float
        Acquisition threshold in dB (true amplitudes below it were not recorded).
    bin_width : float
        Bin width in dB (1 for integer dB).
    convention : {"floor", "round"}
        Meaning of a recorded value (see module docstring).
    ci_level : float
        Level of the profile-likelihood interval.

    Returns
    -------
    BValueFit
        b (per unit magnitude M = dB/20), its Fisher error and interval, delta = b + 1.
    """
    if convention not in ("floor", "round"):
        raise ParameterError(f"convention: expected 'floor' or 'round', got {convention!r}")
    if not bin_width > 0:
        raise ParameterError(f"bin_width: must be > 0, got {bin_width}")
    d = np.asarray(db, dtype=float).ravel()
    if d.size == 0 or not np.all(np.isfinite(d)):
        raise FitError(f"db: {'no data' if d.size == 0 else 'NaN or infinite values'}")
    k = d / bin_width
    if np.any(np.abs(k - np.round(k)) > 1e-9):
        raise FitError(f"db: values are not multiples of bin_width={bin_width:g}")
    lo_edge = d if convention == "floor" else d - bin_width / 2
    hi_edge = lo_edge + bin_width
    keep = hi_edge > threshold_db
    n_below = int((~keep).sum())
    lo_edge, hi_edge = np.maximum(lo_edge[keep], threshold_db), hi_edge[keep]
    n = int(lo_edge.size)
    if n < 2:
        raise FitError(f"db: {n} amplitude(s) above threshold_db={threshold_db:g}; need >= 2")
    # the likelihood depends on the data only through the counts per cell
    # (each cell is identified by its upper edge; only one can straddle the threshold)
    top, cnt = np.unique(hi_edge, return_counts=True)
    low = np.maximum(top - bin_width, threshold_db)
    u = low - threshold_db
    w = top - low
    if np.all(u == 0):
        raise FitError("db: all amplitudes are in the first bin above the threshold; "
                       "b cannot be estimated")

    def loglik(lam: float) -> float:
        return float(np.sum(cnt * (-lam * u + np.log(-np.expm1(-lam * w)))))

    def score(lam: float) -> float:
        return float(np.sum(cnt * (-u + w / np.expm1(lam * w))))

    hi = 1.0
    while score(hi) > 0:
        hi *= 2.0
    lam = optimize.brentq(score, 1e-12, hi, xtol=1e-14, rtol=1e-14)
    ew = np.exp(lam * w)
    info = float(np.sum(cnt * w**2 * ew / (ew - 1.0) ** 2))
    sig_lam = 1.0 / math.sqrt(info)
    q = 0.5 * stats.chi2.ppf(ci_level, 1)
    l_hat = loglik(lam)

    def drop(x: float) -> float:
        return l_hat - loglik(x) - q

    left = max(lam - 1e-9, lam / 2)
    while left > 1e-12 and drop(left) < 0:
        left /= 2
    right = lam * 1.5
    while drop(right) < 0:
        right *= 2
    lo_ci = optimize.brentq(drop, max(left, 1e-12), lam) if drop(max(left, 1e-12)) > 0 else 0.0
    hi_ci = optimize.brentq(drop, lam, right)
    b = lam / _LN10_20
    return BValueFit(
        b=b, sigma=sig_lam / _LN10_20, ci_low=lo_ci / _LN10_20, ci_high=hi_ci / _LN10_20,
        ci_level=ci_level, delta=b + 1.0, n=n, n_below=n_below, threshold_db=float(threshold_db),
        bin_width=float(bin_width), convention=convention,
        method="exact binned MLE (truncated exponential in dB, cell probabilities)",
    )
