"""Alternatives to the power law, normalised on the same range, and which one a scene needs.

Models, each a proper density (or mass) on the fit's range ``[xmin, xmax]`` (``xmax`` may be
inf): exponential, lognormal, stretched exponential (Weibull) and power law with exponential
cutoff ``x^-alpha e^(-lambda x)`` (``lambda >= 0``, no lower threshold on lambda: ln 1.01 =
0.00995 is a legitimate answer). ``powerlaw`` 2.0 does not renormalise the competitors when
xmax is set (their densities integrate to 0.966-0.985); here every normaliser is on the range.

Tests: for non-nested pairs the log-likelihood ratio R with Vuong's normalisation,
``R / (s sqrt(n))`` and two-sided ``p = erfc(|R| / (s sqrt(2n)))``; for the nested pair
(power law inside power law with cutoff) the likelihood-ratio statistic ``2 dl`` whose null
distribution sits on the boundary lambda = 0, the mixture ``0.5 chi2_0 + 0.5 chi2_1``, i.e.
half the chi2_1 p-value.

"Model no more than a scene needs": the preferred model is the power law unless a model
with the same number of parameters (exponential) is significantly better, and a
two-parameter model is preferred only when it is significantly better than the
one-parameter choice (level ``significance``, default 0.1 as CSN).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, special, stats

from aekit.errors import FitError
from aekit.fit.result import PowerLawFit


@dataclass(frozen=True)
class Comparison:
    """Fitted alternatives, the pairwise tests and the verdict in words."""

    models: dict[str, dict]
    tests: list[dict]
    preferred: str
    reason: str
    n: int
    xmin: float
    xmax: float
    significance: float = 0.1
    notes: tuple[str, ...] = field(default_factory=tuple)

    def to_dict(self) -> dict:
        return {
            "models": self.models, "tests": self.tests, "preferred": self.preferred,
            "reason": self.reason, "n": self.n, "xmin": self.xmin,
            "xmax": self.xmax if math.isfinite(self.xmax) else None,
            "significance": self.significance, "notes": list(self.notes),
        }


# ------------------------------------------------------------------ log-normalisers


def _logdiffexp(a: float, b: float) -> float:
    """ln(e^a - e^b) for a >= b."""
    if b == -math.inf:
        return a
    return a + math.log(-math.expm1(b - a)) if a > b else -math.inf


_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)


def _log_integral_u(logg, u0: float, u1: float, panels: int = 64) -> float:
    """ln int_{u0}^{u1} exp(logg(u)) du by composite 16-point Gauss-Legendre (vectorised).

    The integrands here (in u = ln x) are smooth on the scale of a panel, which makes this
    accurate to ~1e-12 at a fraction of the cost of adaptive quadrature inside an optimiser.
    """
    edges = np.linspace(u0, u1, panels + 1)
    half = 0.5 * np.diff(edges)
    mid = 0.5 * (edges[1:] + edges[:-1])
    u = (mid[:, None] + half[:, None] * _GL_X[None, :]).ravel()
    lg = logg(u)
    m = float(np.max(lg))
    if not math.isfinite(m):
        return m
    return m + math.log(float(np.sum(np.exp(lg - m) * np.repeat(half, _GL_X.size)
                                    * np.tile(_GL_W, panels))))


def _dsum_log(logf, a: float, b: float) -> float:
    """ln sum_{k=a}^{b} exp(logf(k)): a direct sum of the first 2000 integers, then the
    midpoint integral int_{A-1/2}^{b+1/2} (relative error ~ f''/(24 f) < 1e-8 there)."""
    top = min(b, a + 1999)
    k = np.arange(a, top + 1, dtype=float)
    lf = logf(k)
    m = float(np.max(lf))
    head = m + math.log(float(np.sum(np.exp(lf - m))))
    if top >= b:
        return head
    u0 = math.log(top + 0.5)
    u1 = math.log(b + 0.5) if math.isfinite(b) else u0 + 50.0
    tail = _log_integral_u(lambda u: logf(np.exp(u)) + u, u0, u1)
    return float(np.logaddexp(head, tail))


class _Model:
    """A two- or one-parameter family on [a, b] with a log-likelihood per point."""

    name = ""
    k = 1

    def __init__(self, x: np.ndarray, a: float, b: float, discrete: bool):
        self.x, self.a, self.b, self.discrete = x, a, b, discrete

    def start(self) -> np.ndarray:
        raise NotImplementedError

    def params(self, th: np.ndarray) -> dict:
        raise NotImplementedError

    def logf(self, th: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Unnormalised log density."""
        raise NotImplementedError

    def lognorm_cont(self, th: np.ndarray) -> float:
        raise NotImplementedError

    def lognorm(self, th: np.ndarray) -> float:
        if self.discrete:
            return _dsum_log(lambda k: self.logf(th, k), self.a, self.b)
        return self.lognorm_cont(th)

    def points(self, th: np.ndarray) -> np.ndarray:
        return self.logf(th, self.x) - self.lognorm(th)

    def fit(self) -> tuple[np.ndarray, float]:
        def nll(th):
            with np.errstate(all="ignore"):
                v = -float(np.sum(self.points(th)))
            return v if math.isfinite(v) else 1e300

        best = None
        for s in self.starts():
            r = optimize.minimize(nll, s, method="Nelder-Mead",
                                  options={"xatol": 1e-6, "fatol": 1e-7, "maxiter": 2000})
            if best is None or r.fun < best.fun:
                best = r
        return best.x, -best.fun

    def starts(self):
        return [self.start()]


class _Exponential(_Model):
    name, k = "exponential", 1

    def start(self):
        return np.array([math.log(1.0 / max(np.mean(self.x - self.a), 1e-300))])

    def params(self, th):
        return {"lambda": math.exp(th[0])}

    def logf(self, th, x):
        return -math.exp(th[0]) * (x - self.a)

    def lognorm_cont(self, th):
        lam = math.exp(th[0])
        d = self.b - self.a
        return -math.log(lam) + (math.log(-math.expm1(-lam * d)) if math.isfinite(d) else 0.0)


class _Lognormal(_Model):
    name, k = "lognormal", 2

    def start(self):
        ln = np.log(self.x)
        return np.array([ln.mean(), math.log(max(ln.std(), 1e-3))])

    def starts(self):
        s = self.start()
        return [s, s + np.array([-2.0 * math.exp(s[1]), 0.5])]

    def params(self, th):
        return {"mu": float(th[0]), "sigma": math.exp(th[1])}

    def logf(self, th, x):
        s = math.exp(th[1])
        z = (np.log(x) - th[0]) / s
        return -0.5 * z * z - np.log(x) - th[1] - 0.5 * math.log(2 * math.pi)

    def lognorm_cont(self, th):
        s = math.exp(th[1])
        za = (math.log(self.a) - th[0]) / s
        zb = (math.log(self.b) - th[0]) / s if math.isfinite(self.b) else math.inf
        if za > 0:  # use the upper tail for accuracy far out
            return _logdiffexp(float(special.log_ndtr(-za)), float(special.log_ndtr(-zb)))
        return _logdiffexp(float(special.log_ndtr(zb)), float(special.log_ndtr(za)))


class _Stretched(_Model):
    """f ~ x^(beta-1) exp(-lambda' (x/xmin)^beta), parameters ln beta, ln lambda'."""

    name, k = "stretched_exponential", 2

    def start(self):
        return np.array([math.log(0.5), math.log(1.0)])

    def starts(self):
        return [np.array([math.log(0.5), 0.0]), np.array([math.log(0.2), math.log(3.0)]),
                np.array([0.0, math.log(1.0 / max(np.mean(self.x / self.a - 1), 1e-3))])]

    def params(self, th):
        return {"beta": math.exp(th[0]), "lambda": math.exp(th[1]) / self.a ** math.exp(th[0])}

    def logf(self, th, x):
        beta, lam = math.exp(th[0]), math.exp(th[1])
        y = x / self.a
        return (beta - 1.0) * np.log(y) - lam * y**beta

    def lognorm_cont(self, th):
        beta, lam = math.exp(th[0]), math.exp(th[1])
        # int_a^b y^(beta-1) e^(-lam y^beta) dx = a/(lam beta) (e^-lam - e^(-lam (b/a)^beta))
        top = -lam * (self.b / self.a) ** beta if math.isfinite(self.b) else -math.inf
        return math.log(self.a / (lam * beta)) + _logdiffexp(-lam, top)


class _Cutoff(_Model):
    """f ~ x^-alpha exp(-lambda x), parameters alpha and lambda' = lambda xmin >= 0."""

    name, k = "power_law_cutoff", 2

    def __init__(self, x, a, b, discrete, alpha0):
        super().__init__(x, a, b, discrete)
        self.alpha0 = alpha0

    def params(self, th):
        return {"alpha": float(th[0]), "lambda": max(float(th[1]), 0.0) / self.a}

    def logf(self, th, x):
        return -th[0] * np.log(x / self.a) - max(th[1], 0.0) * (x / self.a)

    def lognorm_cont(self, th):
        alpha, lam = float(th[0]), max(float(th[1]), 0.0)
        L = math.log(self.b / self.a) if math.isfinite(self.b) else math.inf
        if lam == 0.0:
            from aekit.fit._laws import cont_logq

            return math.log(self.a) + float(cont_logq(np.array(alpha - 1.0), np.array(L)))
        # int over u = ln(x/a) of e^((1-alpha) u - lam e^u); negligible beyond lam e^u ~ 1000
        upper = min(L, max(math.log(50.0 / lam), 0.0) + 3.0)
        val = _log_integral_u(lambda u: (1.0 - alpha) * u - lam * np.exp(u), 0.0, upper)
        return math.log(self.a) + val

    def fit(self):
        def nll(th):
            with np.errstate(all="ignore"):
                v = -float(np.sum(self.points(th)))
            return v if math.isfinite(v) else 1e300

        best = None
        for lam0 in (0.0, 1e-3, 0.05, 1.0):
            r = optimize.minimize(nll, np.array([self.alpha0, lam0]), method="L-BFGS-B",
                                  bounds=[(-20.0, 20.0), (0.0, None)])
            if best is None or r.fun < best.fun:
                best = r
        r = optimize.minimize(nll, best.x, method="Nelder-Mead",
                              options={"xatol": 1e-8, "fatol": 1e-8, "maxiter": 2000})
        x = r.x if r.fun <= best.fun else best.x
        x = np.array([x[0], max(x[1], 0.0)])
        return x, -nll(x)


def _vuong(d: np.ndarray) -> tuple[float, float, float]:
    """(R, normalised R, two-sided p) for pointwise log-likelihood differences d."""
    n = d.size
    R = float(d.sum())
    s = float(d.std())
    if s == 0 or not math.isfinite(s):
        return R, 0.0, 1.0
    return R, R / (s * math.sqrt(n)), float(special.erfc(abs(R) / (s * math.sqrt(2 * n))))


def compare_alternatives(x, fit: PowerLawFit, *, significance: float = 0.1) -> Comparison:
    """Fit the alternatives on the range of ``fit`` and say which model the data need.

    Parameters
    ----------
    x : array-like
        The data that were fitted (values outside ``[fit.xmin, fit.xmax]`` are ignored;
        NaN/inf/non-positive values are dropped when the fit stated that filter).
    fit : PowerLawFit
        The power-law fit whose range and exponent are the reference.
    significance : float
        Level below which a likelihood-ratio p-value counts as significant.

    Returns
    -------
    Comparison
        ``preferred`` (model name) and ``reason`` (a sentence), with every test's R, the
        normalised R, p and direction, and each model's parameters and log-likelihood.
    """
    a = np.asarray(x, dtype=float).ravel()
    a = a[np.isfinite(a) & (a > 0)]
    t = np.sort(a[(a >= fit.xmin) & (a <= fit.xmax)])
    if t.size < 10:
        raise FitError(f"compare_alternatives: only {t.size} values in the fit's range; need 10")
    from aekit.fit.core import Law

    law = Law(fit.discrete, fit.xmin, fit.xmax)
    l_pl = law.loglik_points(fit.alpha, t)
    models: dict[str, dict] = {
        "power_law": {"params": {"alpha": fit.alpha}, "loglik": float(l_pl.sum()), "k": 1}
    }
    pts: dict[str, np.ndarray] = {}
    notes: list[str] = []
    fams = [_Exponential(t, fit.xmin, fit.xmax, fit.discrete),
            _Lognormal(t, fit.xmin, fit.xmax, fit.discrete),
            _Stretched(t, fit.xmin, fit.xmax, fit.discrete),
            _Cutoff(t, fit.xmin, fit.xmax, fit.discrete, fit.alpha)]
    for fam in fams:
        try:
            th, ll = fam.fit()
            p = fam.points(th)
        except (ValueError, ArithmeticError, FloatingPointError) as exc:
            notes.append(f"{fam.name}: fit failed ({exc})")
            continue
        if fam.name == "power_law_cutoff" and ll < models["power_law"]["loglik"]:
            # the nested model can always reproduce the power law: keep the better of the two
            th, p, ll = np.array([fit.alpha, 0.0]), l_pl, float(l_pl.sum())
        models[fam.name] = {"params": fam.params(th), "loglik": float(ll), "k": fam.k}
        pts[fam.name] = p

    tests = []
    for name, p in pts.items():
        d = l_pl - p
        if name == "power_law_cutoff":
            stat = 2.0 * float(p.sum() - l_pl.sum())
            # below 1e-6 the gain is optimiser noise: lambda_hat is on the boundary, stat = 0
            stat = stat if stat > 1e-6 else 0.0
            pv = 0.5 * float(stats.chi2.sf(stat, 1)) if stat > 0 else 1.0
            R = float(d.sum())
            tests.append({"alternative": name, "llr": R, "normalized_llr": None,
                          "p_value": pv, "nested": True,
                          "favours": "power_law_cutoff" if pv < significance else "power_law"})
            continue
        R, Rn, pv = _vuong(d)
        fav = ("power_law" if R > 0 else name) if pv < significance else "neither"
        tests.append({"alternative": name, "llr": R, "normalized_llr": Rn, "p_value": pv,
                      "nested": False, "favours": fav})
    by = {tt["alternative"]: tt for tt in tests}

    # one-parameter choice
    preferred = "power_law"
    why = []
    ex = by.get("exponential")
    if ex is not None and ex["favours"] == "exponential":
        preferred = "exponential"
        why.append(f"the exponential fits significantly better than the power law "
                   f"(R = {ex['llr']:.1f}, p = {ex['p_value']:.2g})")
    elif ex is not None:
        verdict = "is worse" if ex["favours"] == "power_law" else "is not distinguishable"
        why.append(f"the exponential {verdict} (p = {ex['p_value']:.2g})")
    # two-parameter models must beat the one-parameter choice
    better = []
    for name in ("power_law_cutoff", "lognormal", "stretched_exponential"):
        if name not in pts:
            continue
        if preferred == "power_law":
            tt = by[name]
            sig = tt["favours"] == name
            pv = tt["p_value"]
        else:
            _, _, pv = _vuong(pts[preferred] - pts[name])
            sig = pv < significance and models[name]["loglik"] > models[preferred]["loglik"]
        if sig:
            better.append((models[name]["loglik"], name, pv))
        else:
            why.append(f"{name.replace('_', ' ')} adds a parameter without a significant gain "
                       f"(p = {pv:.2g})")
    if better:
        better.sort(reverse=True)
        _, name, pv = better[0]
        head = (f"{name.replace('_', ' ')} is significantly better than the "
                f"{preferred.replace('_', ' ')} (p = {pv:.2g})")
        why = [head, *why[:1]]
        if name == "power_law_cutoff":
            lam = models[name]["params"]["lambda"]
            why.append(f"cutoff lambda = {lam:.3g} (1/lambda = {1 / lam:.3g} data units)")
        preferred = name
    reason = (f"Preferred: {preferred.replace('_', ' ')} — the simplest model the data "
              f"support at significance {significance:g}: " + "; ".join(why) + ".")
    return Comparison(models=models, tests=tests, preferred=preferred, reason=reason,
                      n=int(t.size), xmin=fit.xmin, xmax=fit.xmax, significance=significance,
                      notes=tuple(notes))
