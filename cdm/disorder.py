"""Threshold distributions P0 of the dimensionless restructuring threshold X = d / (d0 q^k).

A line restructures when its load reaches its threshold; in dimensionless form the threshold
variable is ``y = (x / eps_d)^alpha`` (x the local strain), so every method here takes ``y``.

Every distribution exposes the cumulative hazard ``L(y) = -ln(1 - P0(y))`` and its inverse:
the records sampler of :mod:`cdm.engines` works in hazard space, where record values of an
i.i.d. sequence advance by Exp(1). The survival function is never computed as ``1 - cdf``
(it underflows to 0 long before ``sf`` does at large ``y``).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np

from cdm.errors import ParameterError

__all__ = ["Disorder", "Uniform", "Weibull", "disorder_from_dict"]


def _real(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _arr(y: Any) -> np.ndarray:
    return np.asarray(y, dtype=float)


class Disorder:
    """Interface of a threshold distribution on y >= 0 (dimensionless)."""

    kind: str = ""

    def logsf(self, y: Any) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def pdf(self, y: Any) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def hazard_inv(self, L: Any) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def to_dict(self) -> dict[str, Any]:  # pragma: no cover - abstract
        raise NotImplementedError

    # generic forms built on logsf ------------------------------------------------------
    def cum_hazard(self, y: Any) -> np.ndarray:
        """Cumulative hazard L(y) = -ln(1 - P0(y)) (>= 0, +inf where P0 = 1)."""
        return -self.logsf(y)

    def sf(self, y: Any) -> np.ndarray:
        """Survival 1 - P0(y), from the log-survival (never as 1 - cdf)."""
        return np.exp(self.logsf(y))

    def cdf(self, y: Any) -> np.ndarray:
        """P0(y) = -expm1(logsf): accurate at tiny y where P0 ~ y^m."""
        return -np.expm1(self.logsf(y))

    def logcdf(self, y: Any) -> np.ndarray:
        """ln P0(y), accurate both at tiny y and where P0 is close to 1."""
        with np.errstate(divide="ignore"):
            return np.log(self.cdf(y))

    def sample(self, rng: np.random.Generator, size: Any = None) -> np.ndarray:
        """Draw thresholds X by inverting the cumulative hazard of an Exp(1) variate."""
        return self.hazard_inv(rng.standard_exponential(size))


@dataclass(frozen=True)
class Weibull(Disorder):
    """Weibull thresholds, P0(y) = 1 - exp(-y^m), modulus ``m > 0`` (m = 1: exponential).

    In strain units the thresholds t = eps_d X^(1/alpha) are Weibull with modulus alpha m.
    """

    m: float = 1.0
    kind = "weibull"

    def __post_init__(self) -> None:
        if not (_real(self.m) and math.isfinite(self.m) and self.m > 0):
            raise ParameterError(f"Weibull m: must be a finite number > 0, got {self.m!r}")
        object.__setattr__(self, "m", float(self.m))

    def logsf(self, y: Any) -> np.ndarray:
        y = np.maximum(_arr(y), 0.0)
        return -(y**self.m)

    def cum_hazard(self, y: Any) -> np.ndarray:
        return np.maximum(_arr(y), 0.0) ** self.m

    def logcdf(self, y: Any) -> np.ndarray:
        with np.errstate(divide="ignore"):
            return np.log(-np.expm1(-(np.maximum(_arr(y), 0.0) ** self.m)))

    def pdf(self, y: Any) -> np.ndarray:
        """Density dP0/dy = m y^(m-1) exp(-y^m) (0 for y < 0)."""
        y = _arr(y)
        yp = np.where(y > 0, y, 1.0)
        out = np.where(y > 0, self.m * yp ** (self.m - 1.0) * np.exp(-(yp**self.m)), 0.0)
        at0 = 1.0 if self.m == 1 else (0.0 if self.m > 1 else np.inf)
        return np.where(y == 0, at0, out)

    def hazard_inv(self, L: Any) -> np.ndarray:
        """y with cumulative hazard L: y = L^(1/m)."""
        return np.maximum(_arr(L), 0.0) ** (1.0 / self.m)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "weibull", "m": float(self.m)}


@dataclass(frozen=True)
class Uniform(Disorder):
    """Uniform thresholds on [lo, hi] (0 <= lo < hi), P0(y) = (y - lo) / (hi - lo) clipped."""

    lo: float = 0.0
    hi: float = 1.0
    kind = "uniform"

    def __post_init__(self) -> None:
        if not (_real(self.lo) and math.isfinite(self.lo) and self.lo >= 0):
            raise ParameterError(f"Uniform lo: must be a finite number >= 0, got {self.lo!r}")
        if not (_real(self.hi) and math.isfinite(self.hi) and self.hi > self.lo):
            raise ParameterError(f"Uniform hi: must be a finite number > lo = {self.lo}, "
                                 f"got {self.hi!r}")
        object.__setattr__(self, "lo", float(self.lo))
        object.__setattr__(self, "hi", float(self.hi))

    def _u(self, y: Any) -> np.ndarray:
        return np.clip((_arr(y) - self.lo) / (self.hi - self.lo), 0.0, 1.0)

    def cdf(self, y: Any) -> np.ndarray:
        return self._u(y)

    def logsf(self, y: Any) -> np.ndarray:
        with np.errstate(divide="ignore"):
            return np.log1p(-self._u(y))

    def sf(self, y: Any) -> np.ndarray:
        # (hi - y)/(hi - lo) directly: exact near hi, no cancellation in 1 - u
        return np.clip((self.hi - _arr(y)) / (self.hi - self.lo), 0.0, 1.0)

    def logcdf(self, y: Any) -> np.ndarray:
        with np.errstate(divide="ignore"):
            return np.log(self._u(y))

    def pdf(self, y: Any) -> np.ndarray:
        y = _arr(y)
        inside = (y >= self.lo) & (y <= self.hi)
        return np.where(inside, 1.0 / (self.hi - self.lo), 0.0)

    def hazard_inv(self, L: Any) -> np.ndarray:
        """y with cumulative hazard L: lo + (hi - lo)(1 - e^-L); L = inf gives hi."""
        return self.lo + (self.hi - self.lo) * -np.expm1(-np.maximum(_arr(L), 0.0))

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "uniform", "lo": float(self.lo), "hi": float(self.hi)}


def disorder_from_dict(d: Any) -> Disorder:
    """Inverse of ``Disorder.to_dict`` (also accepts a Disorder and returns it)."""
    if isinstance(d, Disorder):
        return d
    if not isinstance(d, dict) or "kind" not in d:
        raise ParameterError(f"disorder: expected a dict with 'kind', got {d!r}")
    kind = str(d["kind"]).lower()
    if kind == "weibull":
        return Weibull(float(d.get("m", 1.0)))
    if kind == "uniform":
        return Uniform(float(d.get("lo", 0.0)), float(d.get("hi", 1.0)))
    raise ParameterError(f"disorder kind: expected 'weibull' or 'uniform', got {d['kind']!r}")
