"""Model parameters of the inverted continuous-damage model, validated, with presets.

Units: E0 is a force per line per unit strain^alpha (newtons; the paper labels it N/m^2),
d0 a force (N), strains are dimensionless. The threshold strain scale is
``eps_d = (d0 / E0)^(1/alpha)`` unless given directly.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field, fields
from typing import Any

from cdm.disorder import Disorder, Weibull, disorder_from_dict
from cdm.errors import ParameterError

__all__ = ["PRESETS", "Params"]


def _num(name: str, value: Any, *, lo: float | None = None, strict: bool = True,
         allow_inf: bool = False) -> float:
    """Validate a real parameter; ``lo`` is an exclusive (strict) or inclusive lower bound."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise ParameterError(f"{name}: expected a number, got {value!r}") from None
    value = float(value)
    if math.isnan(value) or (math.isinf(value) and not (allow_inf and value > 0)):
        raise ParameterError(f"{name}: must be finite, got {value!r}")
    if lo is not None and (value <= lo if strict else value < lo):
        raise ParameterError(f"{name}: must be {'>' if strict else '>='} {lo:g}, got {value!r}")
    return value


def _is_pos(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v) and v > 0


@dataclass(frozen=True)
class Params:
    """Parameters of the model (paper notation), validated on construction.

    Parameters
    ----------
    N0 : int
        Saturation number of force lines (>= 1); the paper's A0/Ap = 784.
    E0 : float
        Line stiffness, force per line per unit strain^alpha (N); > 0.
    d0 : float
        Threshold force scale (N); > 0 unless ``eps_d`` is given (then unused, may be None).
    alpha : float
        Contact-law exponent (1.5 for Hertz); > 0.
    a : float
        Stiffening factor per restructuring; > 0.
    q : float
        Strengthening factor of the threshold per restructuring; > 0. tau = a / q.
    K : int or math.inf
        Maximum number of restructurings per line (>= 1).
    beta : float
        Creation strain scale, N(eps) = N0 (1 - exp(-eps / beta)); 0 = all lines from the start.
    disorder : Disorder
        Threshold distribution P0 (``Weibull(m)`` or ``Uniform(lo, hi)``).
    eps_d : float, optional
        Threshold strain scale given directly (otherwise (d0/E0)^(1/alpha)).
    a_minus_1 : float, optional
        a - 1 given exactly (for a within ~1e-8 of 1); overrides ``a``.

    Notes
    -----
    Use :meth:`replace` (not :func:`dataclasses.replace`) to derive parameter sets: it
    re-derives ``eps_d`` and ``a`` from their sources unless they were given.
    """

    N0: int = 784
    E0: float = 4600.0
    d0: float | None = 3.0
    alpha: float = 1.5
    a: float = 1.01
    q: float = 1.01
    K: int | float = 87
    beta: float = 0.01
    disorder: Disorder = field(default_factory=lambda: Weibull(1.0))
    eps_d: float | None = None
    a_minus_1: float | None = None
    _eps_d_given: bool = field(default=False, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        put = object.__setattr__
        n0 = self.N0
        if isinstance(n0, bool) or not isinstance(n0, numbers.Real) or not math.isfinite(n0) \
                or n0 != int(n0) or n0 < 1:
            raise ParameterError(f"N0: must be an integer >= 1, got {n0!r}")
        put(self, "N0", int(n0))
        put(self, "E0", _num("E0", self.E0, lo=0.0))
        if self.eps_d is None or (self.d0 is not None and _is_pos(self.d0)):
            put(self, "d0", _num("d0", self.d0, lo=0.0))
        # else: eps_d is given directly, d0 is informational only (may be None)
        put(self, "alpha", _num("alpha", self.alpha, lo=0.0))
        if self.a_minus_1 is not None:
            am1 = _num("a_minus_1", self.a_minus_1, lo=-1.0)
            put(self, "a_minus_1", am1)
            put(self, "a", 1.0 + am1)
        put(self, "a", _num("a", self.a, lo=0.0))
        put(self, "q", _num("q", self.q, lo=0.0))
        k = self.K
        if isinstance(k, str) and k.strip().lower() in ("inf", "infinity"):
            k = math.inf
        if isinstance(k, bool) or not isinstance(k, numbers.Real) or math.isnan(k):
            raise ParameterError(f"K: must be an integer >= 1 or inf, got {self.K!r}")
        if math.isinf(k):
            if k < 0:
                raise ParameterError(f"K: must be an integer >= 1 or inf, got {self.K!r}")
            put(self, "K", math.inf)
        else:
            if k != int(k) or k < 1:
                raise ParameterError(f"K: must be an integer >= 1 or inf, got {self.K!r}")
            put(self, "K", int(k))
        put(self, "beta", _num("beta", self.beta, lo=0.0, strict=False))
        if not isinstance(self.disorder, Disorder):
            put(self, "disorder", disorder_from_dict(self.disorder))
        if self.eps_d is None:
            put(self, "eps_d", (self.d0 / self.E0) ** (1.0 / self.alpha))
        else:
            put(self, "eps_d", _num("eps_d", self.eps_d, lo=0.0))
            put(self, "_eps_d_given", True)

    # derived quantities --------------------------------------------------------------
    @property
    def tau(self) -> float:
        """a / q: fragile (> 1), ductile (< 1) or balanced (= 1, the paper's case)."""
        return self.a / self.q

    @property
    def am1(self) -> float:
        """a - 1, exact when ``a_minus_1`` was given."""
        return self.a_minus_1 if self.a_minus_1 is not None else self.a - 1.0

    @property
    def ln_a(self) -> float:
        """ln a, computed as log1p(a - 1)."""
        return math.log1p(self.am1)

    @property
    def finite_K(self) -> bool:
        return not math.isinf(self.K)

    # construction --------------------------------------------------------------------
    @classmethod
    def preset(cls, name: str = "paper", **changes: Any) -> Params:
        """Named parameter set: ``"paper"`` (best reading) or ``"literal"`` (alpha 1, m 2).

        ``"paper"``: alpha 1.5, E0 4600, d0 3, Weibull m 1, a = q = 1.01, K 87, beta 0.01,
        N0 784 (power-law fit exponent 2.63 over eps in [0.005, 0.05]).
        ``"literal"``: the paper's numbers read literally, alpha 1, Weibull m 2, K 100.
        """
        key = str(name).strip().lower()
        if key not in PRESETS:
            raise ParameterError(
                f"preset: expected one of {', '.join(sorted(PRESETS))}, got {name!r}"
            )
        return cls(**{**PRESETS[key](), **changes})

    def replace(self, **changes: Any) -> Params:
        """A copy with ``changes`` applied; eps_d and a re-derived unless given."""
        names = {f.name for f in fields(self) if f.init}
        bad = sorted(set(changes) - names)
        if bad:
            raise ParameterError(f"{bad[0]}: not a parameter of cdm.Params")
        kw = {n: getattr(self, n) for n in names}
        if not self._eps_d_given:
            kw["eps_d"] = None
        if "a" in changes and "a_minus_1" not in changes:
            kw["a_minus_1"] = None
        kw.update(changes)
        return Params(**kw)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict (K = inf as "inf", disorder as {"kind": ..., ...})."""
        return {
            "N0": self.N0,
            "E0": self.E0,
            "d0": self.d0,
            "alpha": self.alpha,
            "a": self.a,
            "q": self.q,
            "K": "inf" if math.isinf(self.K) else int(self.K),
            "beta": self.beta,
            "disorder": self.disorder.to_dict(),
            "eps_d": self.eps_d if self._eps_d_given else None,
            "a_minus_1": self.a_minus_1,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Params:
        """Inverse of :meth:`to_dict` (unknown keys raise ParameterError)."""
        if not isinstance(d, dict):
            raise ParameterError(f"params: expected a dict, got {type(d).__name__}")
        names = {f.name for f in fields(cls) if f.init}
        bad = sorted(set(d) - names)
        if bad:
            raise ParameterError(f"{bad[0]}: not a parameter of cdm.Params")
        kw = dict(d)
        if "disorder" in kw:
            kw["disorder"] = disorder_from_dict(kw["disorder"])
        if isinstance(kw.get("K"), str):
            kw["K"] = math.inf if kw["K"].lower() in ("inf", "infinity") else kw["K"]
        return cls(**kw)


PRESETS = {
    "paper": lambda: {
        "N0": 784, "E0": 4600.0, "d0": 3.0, "alpha": 1.5, "a": 1.01, "q": 1.01, "K": 87,
        "beta": 0.01, "disorder": Weibull(1.0),
    },
    "literal": lambda: {
        "N0": 784, "E0": 4600.0, "d0": 3.0, "alpha": 1.0, "a": 1.01, "q": 1.01, "K": 100,
        "beta": 0.01, "disorder": Weibull(2.0),
    },
}
