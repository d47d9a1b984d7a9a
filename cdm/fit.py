"""Fit the model's constitutive law to a measured force-strain curve (the paper's workflow).

Least squares (:func:`scipy.optimize.least_squares`, trust-region) of F(eps) = N0 E0 sigma/E0
over the chosen free parameters, in log coordinates so that positive parameters stay
positive; uncertainties from the Jacobian at the optimum, (J^T J)^-1 s^2, mapped back by the
delta method. K is treated as a real number during the fit (the analytic law is smooth in K);
the returned Params round it to the nearest integer while ``values["K"]`` keeps the real one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from cdm.analytic import default_grid_step, sigma
from cdm.disorder import Uniform, Weibull
from cdm.errors import NumericalError, ParameterError
from cdm.params import Params

__all__ = ["FREE_PARAMETERS", "CurveFit", "fit_curve", "power_law_exponent"]

# name -> (lower bound of the value for the log map, description)
FREE_PARAMETERS = {
    "eps_d": "threshold strain scale",
    "K": "maximum restructurings per line (real during the fit)",
    "beta": "creation strain scale",
    "m": "Weibull modulus of the threshold disorder",
    "alpha": "contact-law exponent",
    "E0": "line stiffness (N per unit strain^alpha), the force scale",
    "a": "stiffening factor (a - 1 fitted in logs; q follows a so tau stays unchanged)",
}


@dataclass(frozen=True)
class _Model:
    """The numbers the analytic law reads (K may be a real number here)."""

    N0: int
    E0: float
    alpha: float
    eps_d: float
    a: float
    am1: float
    K: float
    beta: float
    disorder: Any
    tau: float

    @property
    def ln_a(self) -> float:
        return math.log1p(self.am1)

    @property
    def finite_K(self) -> bool:
        return not math.isinf(self.K)


def _model(p: Params) -> _Model:
    return _Model(p.N0, p.E0, p.alpha, p.eps_d, p.a, p.am1, float(p.K), p.beta, p.disorder,
                  p.tau)


@dataclass(frozen=True)
class CurveFit:
    """Result of :func:`fit_curve`.

    Attributes
    ----------
    params : Params
        Fitted parameters (K rounded to an integer; eps_d given explicitly).
    values, stderr : dict
        Best value and 1-sigma uncertainty of each free parameter (K real-valued).
    residuals : ndarray
        force - model at the data points (N).
    rms : float
        Root-mean-square residual (N).
    cov : ndarray
        Covariance of the free parameters (in their own units).
    """

    params: Params
    free: tuple[str, ...]
    values: dict[str, float]
    stderr: dict[str, float]
    residuals: np.ndarray
    rms: float
    cov: np.ndarray
    n: int
    form: str
    success: bool
    message: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able summary (no residual array)."""
        return {"params": self.params.to_dict(), "free": list(self.free),
                "values": dict(self.values), "stderr": dict(self.stderr), "rms_n": self.rms,
                "n": self.n, "form": self.form, "success": self.success,
                "message": self.message}


def _get(m: _Model, name: str) -> float:
    if name == "m":
        if not isinstance(m.disorder, Weibull):
            raise ParameterError("free: 'm' needs Weibull disorder")
        return float(m.disorder.m)
    if name == "a":
        return m.am1
    return float(getattr(m, name))


def _set(m: _Model, name: str, value: float) -> _Model:
    from dataclasses import replace

    if name == "m":
        return replace(m, disorder=Weibull(value))
    if name == "a":
        return replace(m, a=1.0 + value, am1=value)
    if name == "K":
        return replace(m, K=max(value, 1.0))
    return replace(m, **{name: value})


def fit_curve(
    eps: Any,
    force: Any,
    *,
    params: Params | None = None,
    free: tuple[str, ...] | list[str] = ("eps_d", "K", "beta"),
    form: str = "full",
    sigma_n: Any = None,
    grid_step: float | None = None,
) -> CurveFit:
    """Least-squares fit of the model force F(eps) (N) to a measured curve.

    Parameters
    ----------
    eps, force : array_like
        Measured strain (dimensionless) and force (N), same length (>= number of free + 2).
    params : Params, optional
        Start values and the fixed parameters (default ``Params.preset("paper")``).
    free : sequence of str
        Parameters to fit, any of ``FREE_PARAMETERS`` (eps_d, K, beta, m, alpha, E0, a).
    form : {"full", "fixed", "infinite"}
        Which constitutive law to fit (see :func:`cdm.sigma`).
    sigma_n : float or array_like, optional
        Force uncertainty (N) per point; uncertainties then follow from it instead of from
        the scatter of the residuals.
    grid_step : float, optional
        Integration step of eq. (1), fixed for the whole fit so the model is smooth in the
        parameters (default from the start values, halved).

    Returns
    -------
    CurveFit
    """
    x = np.asarray(eps, dtype=float).ravel()
    y = np.asarray(force, dtype=float).ravel()
    if x.size != y.size:
        raise ParameterError(f"force: length {y.size} differs from eps length {x.size}")
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    free = tuple(free)
    if not free:
        raise ParameterError("free: give at least one parameter to fit")
    bad = [f for f in free if f not in FREE_PARAMETERS]
    if bad:
        raise ParameterError(
            f"free: unknown parameter {bad[0]!r} (choose from {', '.join(FREE_PARAMETERS)})")
    if len(set(free)) != len(free):
        raise ParameterError("free: a parameter is listed twice")
    if x.size < len(free) + 2:
        raise ParameterError(
            f"eps: {x.size} usable points, need at least {len(free) + 2} for {len(free)} "
            "free parameters")
    if np.any(x < 0):
        raise ParameterError("eps: strains must be >= 0")
    p0 = Params.preset("paper") if params is None else params
    if not isinstance(p0, Params):
        raise ParameterError(f"params: expected cdm.Params, got {type(p0).__name__}")
    if isinstance(p0.disorder, Uniform) and "m" in free:
        raise ParameterError("free: 'm' needs Weibull disorder")
    w = None
    if sigma_n is not None:
        try:
            w = np.broadcast_to(np.asarray(sigma_n, dtype=float), ok.shape)[ok]
        except ValueError:
            raise ParameterError("sigma_n: must be a number or one value per point") from None
        if np.any(~(w > 0)):
            raise ParameterError("sigma_n: must be > 0")
    m0 = _model(p0)
    if "beta" in free and m0.beta == 0:
        m0 = _set(m0, "beta", 1e-3)
    if "a" in free and not m0.am1 > 0:
        raise ParameterError("free: 'a' is fitted as log(a - 1) and needs a > 1 to start")
    if "K" in free and math.isinf(m0.K):
        raise ParameterError("free: 'K' needs a finite start value")
    top = float(np.max(x)) if x.size else 0.0
    h = grid_step if grid_step is not None else 0.5 * default_grid_step(m0, max(top, 1e-12))
    tau = m0.tau

    def build(theta: np.ndarray) -> _Model:
        m = m0
        for name, t in zip(free, theta, strict=True):
            val = math.exp(t)
            if name == "K":
                val = 1.0 + val  # log(K - 1): K >= 1
            m = _set(m, name, val)
        if "a" in free:  # keep tau = a / q fixed
            m = _Model(m.N0, m.E0, m.alpha, m.eps_d, m.a, m.am1, m.K, m.beta, m.disorder, tau)
        return m

    def start(name: str) -> float:
        v = _get(m0, name)
        return math.log(max(v - 1.0, 1e-6)) if name == "K" else math.log(v)

    theta0 = np.array([start(n) for n in free])

    def model_force(m: _Model) -> np.ndarray:
        return m.N0 * m.E0 * sigma(m, x, form=form, grid_step=h)

    # residual of a trial point where the model overflows: very bad, yet small enough that
    # J^T J of the finite differences stays finite
    big = 1e6 * (float(np.max(np.abs(y))) or 1.0)

    def resid(theta: np.ndarray) -> np.ndarray:
        try:
            with np.errstate(all="ignore"):
                r = model_force(build(theta)) - y
        except NumericalError:  # a^K overflow at a trial point: a very bad fit, not a crash
            r = np.full(y.shape, big)
        r = np.clip(np.where(np.isfinite(r), r, big), -big, big)
        return r / w if w is not None else r

    scale = float(np.std(y)) or 1.0
    try:
        sol = least_squares(resid, theta0, method="trf", diff_step=1e-5,
                            f_scale=scale, max_nfev=400)
    except (ValueError, FloatingPointError) as exc:
        raise NumericalError(f"fit_curve: optimisation failed ({exc})") from exc
    mbest = build(sol.x)
    try:
        with np.errstate(all="ignore"):
            r = model_force(mbest) - y
    except NumericalError as exc:
        raise NumericalError(f"fit_curve: the model overflows at the end of the fit ({exc}); "
                             "start from smaller K or a") from exc
    if not np.all(np.isfinite(r)) or np.any(np.abs(r) >= big):
        raise NumericalError("fit_curve: no finite model near the start values (a^K overflows "
                             "or the curve is far off); start from smaller K or a")
    nfree = len(free)
    dof = max(x.size - nfree, 1)
    J = sol.jac
    chi2 = float(np.sum(sol.fun**2))
    s2 = 1.0 if w is not None else chi2 / dof
    try:
        cov_t = np.linalg.pinv(J.T @ J) * s2
    except np.linalg.LinAlgError as exc:
        raise NumericalError("fit_curve: singular Jacobian (parameters not identifiable)"
                             ) from exc
    vals, grads = {}, []
    for name, t in zip(free, sol.x, strict=True):
        v = math.exp(t)
        vals[name] = 1.0 + v if name in ("K", "a") else v
        grads.append(v)  # d value / d theta for both maps (exp and 1 + exp)
    g = np.array(grads)
    cov = cov_t * np.outer(g, g)
    se = {n: float(math.sqrt(max(cov[i, i], 0.0))) for i, n in enumerate(free)}
    fitted = _to_params(p0, mbest, free)
    return CurveFit(params=fitted, free=free, values=vals, stderr=se, residuals=-r,
                    rms=float(np.sqrt(np.mean(r**2))),
                    cov=cov, n=int(x.size), form=form, success=bool(sol.success),
                    message=str(sol.message), extra={"nfev": int(sol.nfev), "chi2": chi2,
                                                     "grid_step": h})


def _to_params(p0: Params, m: _Model, free: tuple[str, ...]) -> Params:
    changes: dict[str, Any] = {"eps_d": m.eps_d, "beta": m.beta, "alpha": m.alpha,
                               "E0": m.E0, "disorder": m.disorder}
    if "K" in free:
        changes["K"] = max(1, round(m.K))
    if "a" in free:
        changes["a_minus_1"] = m.am1
        changes["q"] = m.a / p0.tau
    return p0.replace(**changes)


def power_law_exponent(eps: Any, force: Any, lo: float, hi: float) -> float:
    """Slope of ln F against ln eps by least squares over lo <= eps <= hi (the paper's 2.6).

    Parameters
    ----------
    eps, force : array_like
        Strains (dimensionless) and forces (N); only points with eps and F > 0 are used.
    lo, hi : float
        Strain window (0 < lo < hi).
    """
    x = np.asarray(eps, dtype=float).ravel()
    y = np.asarray(force, dtype=float).ravel()
    if x.size != y.size:
        raise ParameterError(f"force: length {y.size} differs from eps length {x.size}")
    if not (0 < lo < hi):
        raise ParameterError(f"lo, hi: need 0 < lo < hi, got {lo!r}, {hi!r}")
    sel = (x >= lo) & (x <= hi) & (y > 0) & np.isfinite(y)
    if sel.sum() < 2:
        raise ParameterError(f"eps: fewer than 2 points with F > 0 in [{lo:g}, {hi:g}]")
    slope = np.polyfit(np.log(x[sel]), np.log(y[sel]), 1)[0]
    return float(slope)
