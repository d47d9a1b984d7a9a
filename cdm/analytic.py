"""Analytic laws of the model: constitutive curve, critical strain, event statistics.

All stresses are returned as sigma / E0 (dimensionless; sigma is the mean force per line
divided by E0), forces in newtons (F = N0 E0 sigma/E0). Strains are dimensionless.

Numerics (see ``shared/spec/cdm.md`` section 6):

- E[a^k] = H_K(P) = 1 + (a-1) P S_K(aP) with S_K(e^u) = K exprel(K u) / exprel(u), evaluated
  in logs, so K up to 1e5 and the point aP = 1 give finite log H (no O(K) sum, no 0/0).
- K = infinity: 1 - aP = -expm1(ln a + ln P) with ln P from the survival function.
- Eq. (1) (gradual creation) is a convolution with the exponential birth density; it is
  integrated by an exponential integrator that is exact for a piecewise-linear integrand on a
  uniform grid (a first-order IIR filter, :func:`scipy.signal.lfilter`), plus one Richardson
  step. The grid resolves the a^K ramp of width ~ 1/(K p0).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy import special
from scipy.signal import lfilter

from cdm.errors import NumericalError, ParameterError

__all__ = [
    "divergence_asymptote",
    "divergence_prefactor",
    "eps_c",
    "event_rate",
    "force",
    "hardening",
    "harmonic",
    "log_hardening",
    "log_harmonic",
    "log_sigma",
    "sigma",
    "size_distribution",
    "size_law_at",
    "state_probabilities",
    "threshold_density",
]

_FORMS = ("full", "fixed", "infinite")


# --------------------------------------------------------------------------- helpers
def _x(eps: Any) -> np.ndarray:
    x = np.asarray(eps, dtype=float)
    if np.isnan(x).any():
        raise ParameterError("eps: contains NaN")
    return x


def _y(p: Any, x: np.ndarray) -> np.ndarray:
    """Dimensionless threshold variable y = (x / eps_d)^alpha (0 for x <= 0)."""
    return (np.maximum(x, 0.0) / p.eps_d) ** p.alpha


def _logexprel(z: np.ndarray) -> np.ndarray:
    """ln((e^z - 1) / z), finite for every real z (ln of scipy's exprel without overflow)."""
    z = np.asarray(z, dtype=float)
    out = np.zeros_like(z)
    pos, neg = z > 0, z < 0
    zp, zn = z[pos], z[neg]
    out[pos] = zp + np.log(-np.expm1(-zp)) - np.log(zp)
    out[neg] = np.log(-np.expm1(zn)) - np.log(-zn)
    return out


def _log_S(u: np.ndarray, K: float) -> np.ndarray:
    """ln S_K(e^u), S_K(z) = sum_{i<K} z^i = K exprel(K u) / exprel(u) (K may be real)."""
    return math.log(K) + _logexprel(K * u) - _logexprel(u)


def _log_hk(logP: np.ndarray, logQ: np.ndarray, p: Any) -> np.ndarray:
    """ln H_K(P) = ln E[a^k] for P = P0 (tau = 1); K may be inf or a real number >= 1."""
    logP = np.asarray(logP, dtype=float)
    am1, ln_a, K = p.am1, p.ln_a, float(p.K)
    u = ln_a + logP
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        if math.isinf(K):
            if am1 <= 0:  # a <= 1: no divergence, H = (1 - P) / (1 - aP)
                return logQ - np.log(-np.expm1(u)) if am1 < 0 else np.zeros_like(logP)
            inside = u < 0
            out = np.full_like(logP, np.inf)
            out[inside] = logQ[inside] - np.log(-np.expm1(u[inside]))
            return out
        logS = np.where(np.isfinite(logP), _log_S(np.where(np.isfinite(u), u, 0.0), K), 0.0)
        if am1 > 0:
            # 1 + (a-1) P S: positive terms only
            return np.logaddexp(0.0, math.log(am1) + logP + logS)
        if am1 < 0:
            # (1 - P) S + (aP)^K: positive terms only for a < 1
            return np.logaddexp(logQ + logS, K * u)
        return np.zeros_like(logP)


def _logPQ(p: Any, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    y = _y(p, x)
    return p.disorder.logcdf(y), p.disorder.logsf(y)


def _check_form(form: str) -> str:
    if form not in _FORMS:
        raise ParameterError(f"form: expected one of {', '.join(_FORMS)}, got {form!r}")
    return form


# --------------------------------------------------------------------------- harmonic numbers
def harmonic(K: Any) -> np.ndarray | float:
    """Harmonic number H_K = sum_{i=1..K} 1/i (events per line at full loading), via digamma.

    Exact to ~1e-15 relative for every K >= 1 (digamma(K + 1) + Euler's gamma); inf for K = inf.
    """
    k = np.asarray(K, dtype=float)
    out = special.digamma(k + 1.0) + np.euler_gamma
    return float(out) if out.ndim == 0 else out


def log_harmonic(K: Any) -> np.ndarray | float:
    """ln H_K, finite for every K >= 1."""
    h = np.log(np.asarray(harmonic(K), dtype=float))
    return float(h) if h.ndim == 0 else h


# --------------------------------------------------------------------------- hardening
def log_hardening(params: Any, eps: Any) -> np.ndarray:
    """ln E[a^k] of a line at local strain ``eps`` (fixed N0, tau = 1, eq. 2 without x^alpha).

    Finite for K up to 1e5 and beyond (no overflow where a^K exceeds the float range).
    """
    x = _x(eps)
    if params.tau != 1.0:
        return np.log(_hardening_general(params, x))
    logP, logQ = _logPQ(params, x)
    return _log_hk(logP, logQ, params)


def hardening(params: Any, eps: Any) -> np.ndarray:
    """E[a^k] at local strain ``eps`` (fixed N0); H_K(P0) for tau = 1, product formula else."""
    x = _x(eps)
    if params.tau != 1.0:
        return _finite_K_checked(_hardening_general(params, x), params, "hardening")
    with np.errstate(over="ignore"):
        return _finite_K_checked(np.exp(log_hardening(params, x)), params, "hardening")


def state_probabilities(params: Any, eps: Any, kmax: int | None = None) -> np.ndarray:
    """P(k = i), i = 0..kmax, for a line at local strain ``eps`` (fixed N0, any tau).

    P(k >= i) = prod_{j<i} P0(tau^j y): the line reaches state i once the first i thresholds
    (each drawn afresh, threshold j scaled by q^j and load by a^j) are exceeded.

    Returns
    -------
    ndarray, shape (len(eps), kmax + 1)
        Probabilities (rows sum to 1 when kmax = K).
    """
    x = np.atleast_1d(_x(eps))
    K = params.K
    if kmax is None:
        if math.isinf(K):
            raise ParameterError("kmax: required when K = inf")
        kmax = int(K)
    kmax = int(min(kmax, K))
    j = np.arange(kmax)
    y = _y(params, x)[:, None] * params.tau ** j[None, :]
    logPj = params.disorder.logcdf(y)
    logge = np.concatenate([np.zeros((x.size, 1)), np.cumsum(logPj, axis=1)], axis=1)
    ge = np.exp(logge)  # P(k >= i), i = 0..kmax
    out = ge.copy()
    out[:, :-1] -= ge[:, 1:]
    if kmax < K:
        out[:, -1] = ge[:, -1] - np.exp(logge[:, -1] + params.disorder.logcdf(
            _y(params, x) * params.tau**kmax))
    return out


_BLOCK_ELEMENTS = 1 << 21  # 16 MB per float64 temporary of the general-tau state sum


def _hardening_general(params: Any, x: np.ndarray, chunk: int = 512) -> np.ndarray:
    """E[a^k] = 1 + (a-1) sum_{i=1..K} a^(i-1) prod_{j<i} P0(tau^j y) for any tau (chunked).

    Stops early once the products vanish (tau < 1) or once every P_j rounds to 1 (tau > 1,
    the remaining sum is then geometric and added in closed form).
    """
    shape = x.shape
    if params.am1 == 0:  # a = 1: no stiffening, E[a^k] = 1 whatever the state sum
        return np.ones(shape)
    flat = x.ravel()
    rows = max(1, _BLOCK_ELEMENTS // chunk)
    if flat.size > rows:
        # bound the (points x chunk) temporaries: the eq. (1) grid has up to 2e6 nodes, which
        # asked for ~24 GB at once and got the process OOM-killed (found by fuzzing)
        return np.concatenate([_hardening_general(params, flat[i:i + rows], chunk)
                               for i in range(0, flat.size, rows)]).reshape(shape)
    y = _y(params, flat)
    K, ln_a, am1, tau = params.K, params.ln_a, params.am1, params.tau
    logacc = np.full(y.shape, -np.inf)  # ln of the running sum
    logprod = np.zeros(y.shape)  # ln prod_{j<i} P_j
    i0 = 1
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        while i0 <= K:
            n = int(min(chunk, K - i0 + 1))
            jj = np.arange(i0 - 1, i0 - 1 + n)
            logPj = params.disorder.logcdf(y[:, None] * np.exp(jj[None, :] * math.log(tau)))
            lp = logprod[:, None] + np.cumsum(logPj, axis=1)
            terms = (jj[None, :]) * ln_a + lp  # i - 1 = jj
            logacc = np.logaddexp(logacc, special.logsumexp(terms, axis=1))
            logprod = lp[:, -1]
            i0 += n
            alive = logprod > -800.0  # products not yet negligible
            if not alive.any():
                break
            if tau > 1 and np.all(logPj[alive, -1] > -1e-17) and i0 <= K:
                # P_j == 1 from here on: sum_{i=i0..K} a^(i-1) = a^(i0-1) S_{K-i0+1}(a)
                rest = K - i0 + 1
                if math.isinf(rest):
                    tail = math.inf if ln_a >= 0 else (i0 - 1) * ln_a - math.log(-math.expm1(
                        ln_a))
                else:
                    tail = (i0 - 1) * ln_a + float(_log_S(np.array([ln_a]), rest)[0])
                logacc[alive] = np.logaddexp(logacc[alive], logprod[alive] + tail)
                break
            if i0 > 10_000_000:
                raise NumericalError(
                    f"K = inf with tau = {tau:.12g}: the state sum does not converge within "
                    "1e7 terms; give a finite K")
        if am1 == 0:
            return np.ones(shape)
        if am1 > 0:
            out = np.exp(np.logaddexp(0.0, math.log(am1) + logacc))
        else:
            out = 1.0 - np.exp(math.log(-am1) + logacc)
    return out.reshape(shape)


# --------------------------------------------------------------------------- constitutive law
def log_sigma(params: Any, eps: Any, *, form: str = "fixed") -> np.ndarray:
    """ln(sigma / E0) for ``form`` "fixed" or "infinite" (finite where sigma overflows)."""
    _check_form(form)
    if form == "full":
        with np.errstate(divide="ignore"):
            return np.log(sigma(params, eps, form="full"))
    x = _x(eps)
    p = params if form == "fixed" else _with_K(params, math.inf)
    with np.errstate(divide="ignore"):
        return params.alpha * np.log(np.maximum(x, 0.0)) + log_hardening(p, x)


def sigma(params: Any, eps: Any, *, form: str = "full", grid_step: float | None = None
          ) -> np.ndarray:
    """Constitutive law sigma(eps) / E0 of the model (paper eqs. 1-3, alpha restored).

    Parameters
    ----------
    params : Params
    eps : array_like
        Imposed strain(s) (dimensionless, >= 0).
    form : {"full", "fixed", "infinite"}
        "full": eq. (1), lines created as N0 (1 - exp(-eps/beta)) (beta = 0 gives "fixed");
        "fixed": eq. (2), N0 lines from the start; "infinite": eq. (3), K = inf, fixed N0
        (+inf from eps_c on).
    grid_step : float, optional
        Step of the internal integration grid of the "full" form (default: resolves the
        hardening ramp, relative error < 1e-6 against adaptive quadrature, see docs/cdm.md).

    Returns
    -------
    ndarray
        sigma / E0, same shape as ``eps``.
    """
    _check_form(form)
    x = _x(eps)
    if form == "infinite":
        params = _with_K(params, math.inf)
    if form != "full" or params.beta == 0:
        with np.errstate(over="ignore"):
            if params.tau != 1.0:
                out = np.maximum(x, 0.0) ** params.alpha * _hardening_general(params, x)
            else:
                out = np.exp(log_sigma(params, x, form="fixed"))
        return _finite_K_checked(out, params, "sigma")
    if not params.finite_K and params.tau == 1.0 and params.am1 > 0:
        return _full_infinite_K(params, x, grid_step)
    return _convolve_creation(lambda e: sigma(params, e, form="fixed"), x, params,
                              grid_step=grid_step)


def _finite_K_checked(out: np.ndarray, params: Any, what: str) -> np.ndarray:
    """With finite K the law is bounded by a^K x^alpha: inf/NaN is float64 overflow, not physics.

    Raised instead of returned so that inf does not propagate (the "full" form would turn it
    into NaN); K = inf keeps its genuine +inf beyond eps_c.
    """
    if params.finite_K and not np.all(np.isfinite(out)):
        raise NumericalError(
            f"{what}: overflows float64 (a^K = exp({params.K * params.ln_a:.4g}) for K = "
            f"{params.K}, a = {params.a}); use cdm.log_sigma / cdm.log_hardening"
        )
    return out


def _scaled_exp1(z: np.ndarray) -> np.ndarray:
    """e^z E1(z) for z > 0 without overflow (asymptotic series beyond z = 500)."""
    z = np.asarray(z, dtype=float)
    big = z > 500.0
    zs = np.where(big, 1.0, z)
    out = np.exp(zs) * special.exp1(zs)
    zb = np.where(big, z, 1.0)
    asym = (1.0 - 1.0 / zb + 2.0 / zb**2 - 6.0 / zb**3 + 24.0 / zb**4) / zb
    return np.where(big, asym, out)


def _full_infinite_K(params: Any, x: np.ndarray, grid_step: float | None) -> np.ndarray:
    """Eq. (1) with K = inf: subtract the pole C/(eps_c - u) and convolve it exactly.

    The integrand diverges as C/(eps_c - u); its convolution with the birth density is
    (C/beta) [e^z1 E1(z1) - e^(-eps/beta) e^z0 E1(z0)], z1 = (eps_c - eps)/beta,
    z0 = eps_c/beta (the logarithmic divergence of spec section 3). The remainder is smooth
    and goes to the grid integrator, so the result stays accurate right up to eps_c.
    """
    ec, C, beta = eps_c(params), divergence_prefactor(params), params.beta

    def f_reg(e: np.ndarray) -> np.ndarray:
        below = e < ec
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            f = sigma(params, np.where(below, e, 0.0), form="fixed")
            return np.where(below, f - C / (ec - np.where(below, e, 0.0)), 0.0)

    below = x < ec
    xb = np.where(below, x, 0.0)
    reg = _convolve_creation(f_reg, xb, params, grid_step=grid_step)
    with np.errstate(over="ignore", under="ignore"):
        pole = (C / beta) * (_scaled_exp1((ec - xb) / beta)
                             - np.exp(-xb / beta) * _scaled_exp1(np.full_like(xb, ec / beta)))
    return np.where(below, reg + pole, np.inf)


def force(params: Any, eps: Any, *, form: str = "full", grid_step: float | None = None
          ) -> np.ndarray:
    """Force F = N0 E0 sigma/E0 on the sample (newtons) at strain ``eps``."""
    return params.N0 * params.E0 * sigma(params, eps, form=form, grid_step=grid_step)


def _with_K(params: Any, K: float) -> Any:
    if params.K == K:
        return params
    if hasattr(params, "replace"):
        return params.replace(K=K)
    from dataclasses import replace

    return replace(params, K=K)


def default_grid_step(params: Any, eps_top: float) -> float:
    """Internal step of the eq. (1) integrator: resolves the a^K ramp and the birth scale.

    The hardening ramp of E[a^k] has a strain width ~ 1/(K p0) (p0 the threshold density in
    strain); its curvature sets the error of the piecewise-linear integrator.
    """
    probe = np.linspace(0.0, max(eps_top, params.eps_d * 1e-3), 2049)[1:]
    dens = threshold_density(params, probe)
    if params.am1 > 0:
        # the ramp of (aP)^K sits where 1 - P0 ~ 1 - 1/a: only the density there matters
        near = params.disorder.sf(_y(params, probe)) <= min(1.0, 4.0 * params.am1 / params.a)
        if near.any():
            dens = dens[near]
    p0max = float(np.max(dens))
    # (aP)^K varies on a scale 1/K in P beyond eps_c; with K = inf the scale is 1/ln a
    k_eff = 1.0 / params.ln_a if params.am1 > 0 else 1.0
    if params.finite_K:
        k_eff = float(params.K)
    width = 1.0 / max(p0max * max(k_eff, 1.0), 1e-300)
    # factors measured against adaptive quadrature (benchmarks/bench_cdm.py): rel err < 1e-6
    h = min(eps_top / 20000.0, width / 12.0, params.beta / 40.0, params.eps_d / 80.0)
    return max(h, eps_top / 1.0e6)  # cap the cost at a million nodes (about 0.5 s)


def _convolve_creation(f, x: np.ndarray, params: Any, *, grid_step: float | None = None
                       ) -> np.ndarray:
    """integral_0^eps g(eps - u) f(u) du with g(e) = exp(-e/beta)/beta, for every eps in x.

    Exponential integrator: exact when f is linear between grid nodes (and between the last
    node and the query point); one Richardson step (h, h/2) removes the O(h^2) term.
    """
    xf = x.ravel()
    top = float(np.max(xf)) if xf.size else 0.0
    if top <= 0:
        return np.zeros_like(x)
    h = grid_step if grid_step is not None else default_grid_step(params, top)
    if not h > 0:
        raise ParameterError(f"grid_step: must be > 0, got {grid_step!r}")
    fq = f(xf)  # f at the query points, shared by both resolutions
    # f on the h/2 grid once; its even nodes are the h grid exactly (2k * (h/2) == k * h in
    # floating point), so the coarse pass costs no evaluation of f (a third of the work for
    # the general-tau state sum). The h/2 grid always has 2n + 1 nodes: a node past the top
    # changes no value the queries read (the recursion is causal).
    n = max(math.ceil(top / h), 1)
    nodes2 = np.arange(2 * n + 1) * (h / 2.0)
    with np.errstate(over="ignore", invalid="ignore"):
        fn2 = f(nodes2)
    i_h = _exp_integrate(nodes2[::2], fn2[::2], xf, fq, params.beta, h)
    i_h2 = _exp_integrate(nodes2, fn2, xf, fq, params.beta, h / 2.0)
    with np.errstate(invalid="ignore", over="ignore"):
        out = np.where(np.isfinite(i_h2) & np.isfinite(i_h), (4.0 * i_h2 - i_h) / 3.0, i_h2)
    out = np.where(xf > 0, out, 0.0)
    return out.reshape(x.shape)


def _weights(r: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """decay e^-r and the exact weights of f at the left (A1) and right (A0 - A1) node."""
    r = np.asarray(r, dtype=float)
    decay = np.exp(-r)
    a0 = -np.expm1(-r)
    small = r < 1e-3
    rs = np.where(small, 1.0, r)
    a1 = np.where(small, r / 2 - r**2 / 3 + r**3 / 8 - r**4 / 30,
                  (a0 - rs * decay) / rs)
    return decay, a1, a0 - a1


def _exp_integrate(nodes: np.ndarray, fn: np.ndarray, xq: np.ndarray, fq: np.ndarray,
                   beta: float, h: float) -> np.ndarray:
    """Integral at the query points xq from f on the uniform grid ``nodes`` (step h)."""
    n = nodes.size - 1
    with np.errstate(over="ignore", invalid="ignore"):
        decay, wl, wr = _weights(np.array(h / beta))
        drive = np.empty(n + 1)
        drive[0] = 0.0
        drive[1:] = wl * fn[:-1] + wr * fn[1:]
        # I_{j+1} = e^{-h/beta} I_j + drive_{j+1}: a first-order recursive filter
        bad = ~np.isfinite(drive)
        if bad.any():  # +inf (K = inf beyond eps_c) stays +inf; lfilter would make it NaN
            first = int(np.argmax(bad))
            head = lfilter([1.0], [1.0, -float(decay)], drive[:first])
            In = np.concatenate([head, np.full(n + 1 - first, drive[first])])
        else:
            In = lfilter([1.0], [1.0, -float(decay)], drive)
        j = np.clip(np.floor(xq / h).astype(np.int64), 0, n)
        d = np.maximum(xq - nodes[j], 0.0)
        dq, wlq, wrq = _weights(d / beta)
        # a zero weight times an infinite f (K = inf beyond eps_c) must give 0, not NaN
        out = dq * In[j] + np.where(wlq > 0, wlq * fn[j], 0.0) + np.where(wrq > 0, wrq * fq, 0.0)
    return out


# --------------------------------------------------------------------------- critical strain
def eps_c(params: Any) -> float:
    """Critical strain of K = infinity: P0(eps_c) = 1/a (tau = 1); inf when a <= 1.

    Computed in hazard space, L_c = ln a - ln(a - 1), so a - 1 down to 1e-300 is fine.
    For finite K it is the pseudo-critical strain where E[a^k] = 1 + (a-1) K / a.
    """
    if params.am1 <= 0:
        return math.inf
    Lc = params.ln_a - math.log(params.am1)
    yc = float(params.disorder.hazard_inv(Lc))
    if params.disorder.cdf(yc) < 1.0 / params.a * (1 - 1e-12):
        return math.inf  # bounded support never reaches 1/a (cannot happen for a > 1)
    return float(params.eps_d * yc ** (1.0 / params.alpha))


def threshold_density(params: Any, eps: Any) -> np.ndarray:
    """p0(eps) = dP0/deps, density of a line's first threshold in strain units (per strain)."""
    x = np.maximum(_x(eps), 0.0)
    y = _y(params, x)
    with np.errstate(divide="ignore", invalid="ignore"):
        dydx = params.alpha * x ** (params.alpha - 1.0) / params.eps_d**params.alpha
        out = params.disorder.pdf(y) * dydx
    return np.where(np.isfinite(out), out, np.inf)


def divergence_prefactor(params: Any) -> float:
    """C with sigma/E0 ~ C / (eps_c - eps) near eps_c (fixed N0, K = inf).

    C = eps_c^alpha (1 - 1/a) / (a p0(eps_c)); the paper's eq. (4) lacks eps_c^alpha (1 - 1/a).
    """
    ec = eps_c(params)
    if math.isinf(ec):
        raise NumericalError("divergence_prefactor: no divergence for a <= 1 (eps_c = inf)")
    p0 = float(threshold_density(params, ec))
    return ec**params.alpha * (params.am1 / params.a) / (params.a * p0)


def divergence_asymptote(params: Any, eps: Any) -> np.ndarray:
    """Leading divergence C / (eps_c - eps) of sigma/E0 (fixed N0, K = inf), for eps < eps_c."""
    x = _x(eps)
    with np.errstate(divide="ignore"):
        return divergence_prefactor(params) / (eps_c(params) - x)


# --------------------------------------------------------------------------- event statistics
def _need_tau1(params: Any, what: str) -> None:
    if params.tau != 1.0:
        raise ParameterError(f"{what}: exact only for tau = a/q = 1, got tau = {params.tau:g}")


def _sizes(s: Any) -> np.ndarray:
    s = np.asarray(s, dtype=float)
    if np.any(s < 1) or np.any(s != np.floor(s)):
        raise ParameterError("s: sizes must be integers >= 1")
    return s


def size_law_at(params: Any, eps: Any, s: Any) -> np.ndarray:
    """Instantaneous size law at local strain eps (fixed N0): P0^(s-1) / S_K(P0), s = 1..K.

    A truncated geometric (mean ~ 1/(1 - P0)), not a power law. Shape broadcast(eps, s).
    """
    _need_tau1(params, "size_law_at")
    x, s = np.broadcast_arrays(_x(eps), _sizes(s))
    logP, _ = _logPQ(params, x)
    lS = _log_geometric_sum(logP, params.K)
    with np.errstate(invalid="ignore"):
        # s = 1 separately: (s - 1) * ln P is 0 * -inf where P = 0
        out = np.where(s == 1, np.exp(-lS), np.exp((s - 1) * logP - lS))
    return np.where(s <= params.K, out, 0.0)


def _log_geometric_sum(logP: np.ndarray, K: float) -> np.ndarray:
    """ln sum_{i<K} P^i (= -ln(1 - P) for K = inf); 0 where P = 0."""
    finite = np.isfinite(logP)
    lp = np.where(finite, logP, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        lS = _log_S(lp, float(K)) if math.isfinite(K) else -np.log(-np.expm1(lp))
    return np.where(finite, lS, 0.0)


def event_rate(params: Any, eps: Any, s: Any = None, *, form: str = "fixed") -> np.ndarray:
    """Events per line per unit strain at strain eps (tau = 1).

    Fixed N0: p0(eps) P0(eps)^(s-1) for one size s (1 <= s <= K), or the total
    p0 S_K(P0) when ``s`` is None. ``form="full"`` convolves with the creation density (eq. 1).
    """
    _need_tau1(params, "event_rate")
    _check_form(form)

    def fixed(e: np.ndarray) -> np.ndarray:
        logP, _ = _logPQ(params, e)
        p0 = threshold_density(params, e)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            if s is None:
                return p0 * np.exp(_log_geometric_sum(logP, params.K))
            ss = _sizes(s)
            r = np.where(ss == 1, p0, p0 * np.exp((ss - 1) * logP))
            return np.where(ss <= params.K, r, 0.0)

    x = _x(eps)
    if form == "fixed" or params.beta == 0:
        return fixed(x)
    if s is not None and np.ndim(s) > 0:
        raise ParameterError("s: give one size (or None) with form='full'")
    return _convolve_creation(fixed, x, params)


def size_distribution(params: Any, s: Any, eps_max: float = math.inf, *,
                      form: str | None = None) -> np.ndarray:
    """Expected number of events of size s per line (per N0) over the loading to eps_max.

    Fixed N0 (beta = 0 or form="fixed"): P0(eps_max)^s / s for 1 <= s <= K (exactly 1/s at
    full loading). With creation (beta > 0): (1/s) integral_0^eps_max g(e) P0(eps_max - e)^s de.
    K = inf and eps_max = inf: loading stops at eps_c, giving a^-s / s (fixed N0).

    Parameters
    ----------
    s : array_like of int
        Sizes (>= 1).
    eps_max : float
        Final strain (inf = full loading).
    form : {"fixed", "full"}, optional
        Default: "full" when beta > 0, else "fixed".
    """
    _need_tau1(params, "size_distribution")
    s = _sizes(s)
    if form is None:
        form = "full" if params.beta > 0 else "fixed"
    if form not in ("fixed", "full"):
        raise ParameterError(f"form: expected 'fixed' or 'full', got {form!r}")
    em = float(eps_max)
    if not em > 0:
        raise ParameterError(f"eps_max: must be > 0, got {eps_max!r}")
    if math.isinf(em) and not params.finite_K:
        em = eps_c(params)
    inside = s <= params.K
    if math.isinf(em):
        return np.where(inside, 1.0 / s, 0.0)
    if form == "fixed" or params.beta == 0:
        logP = float(params.disorder.logcdf(_y(params, np.array(em))))
        with np.errstate(under="ignore"):
            return np.where(inside, np.exp(s * logP) / s, 0.0)
    # creation: substitute v = G(e) = 1 - exp(-e/beta), so g(e) de = dv; Gauss-Legendre panels
    vmax = -math.expm1(-em / params.beta)
    nodes, weights = np.polynomial.legendre.leggauss(48)
    edges = vmax * (1.0 - np.geomspace(1.0, 1e-9, 41))  # dense near v = vmax (young lines)
    edges = np.unique(np.concatenate([[0.0], edges, [vmax]]))
    lo, hi = edges[:-1], edges[1:]
    v = (0.5 * (hi - lo))[:, None] * nodes[None, :] + (0.5 * (hi + lo))[:, None]
    w = ((0.5 * (hi - lo))[:, None] * weights[None, :]).ravel()
    birth = -params.beta * np.log1p(-v.ravel())
    logP = params.disorder.logcdf(_y(params, np.maximum(em - birth, 0.0)))
    with np.errstate(under="ignore", invalid="ignore"):
        vals = np.exp(np.outer(s.ravel(), logP)) @ w
    out = vals.reshape(s.shape) / s
    return np.where(inside, out, 0.0)
