"""The result object of a power-law fit and its comparison with a reference exponent."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

# A fitted exponent is "consistent" with a reference when they differ by at most this many
# combined standard errors, sqrt(sigma^2 + err^2) (two-sided ~95 %).
CONSISTENT_Z = 2.0


def compare_reference(alpha: float, sigma: float, ref: float, err: float | None) -> dict:
    """z-score of ``alpha - ref`` with the errors added in quadrature."""
    e = 0.0 if err is None else float(err)
    scale = math.sqrt(sigma**2 + e**2)
    z = (alpha - ref) / scale if scale > 0 else math.copysign(math.inf, alpha - ref)
    return {
        "delta": float(ref),
        "err": e,
        "difference": float(alpha - ref),
        "z": float(z),
        "consistent": bool(abs(z) <= CONSISTENT_Z),
    }


@dataclass(frozen=True)
class PowerLawFit:
    """Maximum-likelihood power-law fit ``p(x) ~ x^-alpha`` on ``[xmin, xmax]``.

    Attributes
    ----------
    alpha : float
        Exponent (any real number for a truncated fit).
    sigma : float
        Standard error from the Fisher information, ``1/sqrt(n_tail Var_alpha(ln X))``.
    ci_low, ci_high, ci_level : float
        Confidence interval of alpha and its level (``ci_method`` says how it was made).
    xmin, xmax : float
        Fitted range in data units (``xmax = inf``: untruncated).
    n : int
        Valid input values (after any stated filter); ``n_tail`` of them lie in the range.
    discrete : bool
        Integer data fitted with the discrete law ``k^-alpha``.
    method : str
        Words describing the estimator and how the range was chosen.
    p_value : float
        Goodness-of-fit p-value (bootstrap or Monte Carlo); NaN when none was run.
    ks : float
        Exact two-sided KS distance between the range's data and the fitted law.
    loglik : float
        Log-likelihood at alpha (density per data unit, or mass for discrete data).
    n_dropped, filter_note
        Values removed by ``drop_invalid`` and a sentence saying which.
    reference : dict or None
        ``{delta, err, difference, z, consistent}`` against a reference exponent.
    notes : tuple of str
        Warnings in words (e.g. the data look upper-truncated).
    """

    alpha: float
    sigma: float
    ci_low: float
    ci_high: float
    ci_level: float
    xmin: float
    xmax: float
    n: int
    n_tail: int
    discrete: bool
    method: str
    p_value: float = math.nan
    ks: float = math.nan
    loglik: float = math.nan
    n_dropped: int = 0
    filter_note: str = ""
    reference: dict | None = None
    ci_method: str = ""
    n_bootstrap: int = 0
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def ci(self) -> tuple[float, float]:
        """(ci_low, ci_high)."""
        return (self.ci_low, self.ci_high)

    @property
    def truncated(self) -> bool:
        return math.isfinite(self.xmax)

    def _law(self):
        from aekit.fit.core import Law

        return Law(self.discrete, self.xmin, self.xmax)

    def pdf(self, x) -> np.ndarray:
        """Fitted density (continuous, per data unit) or mass (discrete) at x; 0 off the range."""
        x = np.asarray(x, dtype=float)
        law = self._law()
        inside = (x >= self.xmin) & (x <= self.xmax)
        if self.discrete:
            inside &= x == np.round(x)
        xs = np.where(inside, x, self.xmin)
        return np.where(inside, np.exp(law.loglik_points(self.alpha, xs)), 0.0)

    def ccdf(self, x) -> np.ndarray:
        """P(X >= x) of the fitted law (1 below xmin, 0 above xmax); plot against the data's."""
        x = np.asarray(x, dtype=float)
        law = self._law()
        xs = np.clip(x, self.xmin, self.xmax if self.truncated else np.inf)
        if self.discrete:
            k = np.ceil(xs)  # P(X >= x) = 1 - P(X <= ceil(x) - 1)
            below = np.maximum(k - 1.0, self.xmin)
            out = 1.0 - np.where(k - 1.0 < self.xmin, 0.0, law.cdf(self.alpha, below))
        else:
            out = 1.0 - law.cdf(self.alpha, xs)
        out = np.where(x <= self.xmin, 1.0, out)
        return np.where(x > self.xmax, 0.0, out)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict with the keys of the CLI contract (plus the extras)."""
        d = asdict(self)
        d["notes"] = list(self.notes)
        d["xmax"] = self.xmax if self.truncated else None
        d["p_value"] = None if math.isnan(self.p_value) else self.p_value
        return d

    def summary(self) -> str:
        """One or two sentences in words, including the comparison with the reference."""
        kind = "discrete" if self.discrete else "continuous"
        rng = f"[{self.xmin:.4g}, {self.xmax:.4g}]" if self.truncated else f"[{self.xmin:.4g}, inf)"
        pct = round(100 * self.ci_level)
        s = (
            f"alpha = {self.alpha:.4f} +- {self.sigma:.4f} ({pct} % interval "
            f"{self.ci_low:.4f} to {self.ci_high:.4f}) from {self.n_tail} of {self.n} values, "
            f"{kind} power law on {rng}"
        )
        if not math.isnan(self.p_value):
            verdict = "not rejected" if self.p_value >= 0.1 else "rejected"
            s += f"; goodness of fit p = {self.p_value:.2f} ({verdict} at 0.1)"
        s += "."
        if self.reference is not None:
            r = self.reference
            word = "consistent" if r["consistent"] else "not consistent"
            s += (
                f" This is {word} with the reference {r['delta']:g} +- {r['err']:g} "
                f"(difference {r['difference']:+.3f}, z = {r['z']:+.1f})."
            )
        if self.filter_note:
            s += f" Input: {self.filter_note}."
        return s
