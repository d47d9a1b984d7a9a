"""``fit_power_law``: validate, choose the range, fit, attach errors, GoF and a reference."""

from __future__ import annotations

import math
import warnings

import numpy as np

from aekit.errors import FitError, ParameterError
from aekit.fit.bootstrap import Progress, parametric_pvalue, semiparametric_pvalue
from aekit.fit.core import Law, interval_from_wbar, ks_distance, sigma_from_alpha
from aekit.fit.result import PowerLawFit, compare_reference
from aekit.fit.validate import check_bound, clean_data


class FitWarning(UserWarning):
    """A fit was made but its assumptions look doubtful (the message says why)."""


# an untruncated fit is flagged when the largest value is this improbable under it
_TRUNCATION_P = 0.01


def fit_power_law(
    x,
    *,
    discrete: bool = False,
    xmin: float | str | None = None,
    xmax: float | str | None = None,
    min_tail: int = 10,
    ci_level: float = 0.68,
    bootstrap: int = 0,
    seed: int | np.random.Generator | None = None,
    progress: Progress = None,
    reference: float | None = None,
    reference_err: float | None = None,
    drop_invalid: bool = False,
    ks: str = "exact",
    p_threshold: float = 0.1,
    n_sims: int = 100,
    name: str = "x",
) -> PowerLawFit:
    """Maximum-likelihood power-law fit ``p(x) ~ x^-alpha`` on ``[xmin, xmax]``.

    Parameters
    ----------
    x : array-like
        Data (data units: V, eu, sizes, ...). Must be finite and positive.
    discrete : bool
        Integer data and the discrete law ``k^-alpha`` on ``xmin..xmax``.
    xmin : None, float or "auto"
        Lower end of the range: None = the smallest value; a number; "auto" = the xmin that
        minimises the exact KS distance (CSN 2009).
    xmax : None, float or "auto"
        Upper end: None = untruncated; a number (values above it are outside the range);
        "auto" = the widest [xmin, xmax] whose Monte Carlo p-value exceeds ``p_threshold``
        (Deluca & Corral 2013; overrides ``xmin``).
    min_tail : int
        Fewest values allowed in the range (and for xmin candidates of the KS scan).
    ci_level : float
        Level of the confidence interval (exact Gamma interval for untruncated continuous
        fits, profile likelihood otherwise).
    bootstrap : int
        Replicates of the goodness-of-fit bootstrap (0: none, ``p_value`` NaN).
    seed : int or Generator, optional
        Random numbers of the bootstrap / Monte Carlo.
    progress : bool, callable or None
        Progress bar of long loops (None: only on a terminal); a callable gets (done, total).
    reference, reference_err : float, optional
        Reference exponent and its uncertainty (the paper: 1.15, 0.05).
    drop_invalid : bool
        Drop NaN, inf and non-positive values (count stated in the result) instead of raising.
    ks : {"exact", "csn"}
        KS statistic of the xmin scan ("csn": the left-limit variant of CSN's code).
    p_threshold, n_sims : float, int
        Acceptance p-value and replicates of the ``xmax="auto"`` range search.
    name : str
        Name of the data in error messages (the CLI passes the column name).

    Returns
    -------
    PowerLawFit

    Raises
    ------
    FitError
        Invalid data, too few values in the range, all values equal, xmin above the data.
    ParameterError
        Invalid arguments.
    """
    if not 0 < ci_level < 1:
        raise ParameterError(f"ci_level: must be in (0, 1), got {ci_level}")
    if int(min_tail) != min_tail or min_tail < 2:
        raise ParameterError(f"min_tail: must be an integer >= 2, got {min_tail}")
    if int(bootstrap) != bootstrap or bootstrap < 0:
        raise ParameterError(f"bootstrap: must be an integer >= 0, got {bootstrap}")
    if reference_err is not None and not reference_err >= 0:
        raise ParameterError(f"reference_err: must be >= 0, got {reference_err}")
    if reference_err is not None and reference is None:
        raise ParameterError("reference_err: given without reference")
    min_tail = int(min_tail)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    data = clean_data(x, discrete=discrete, drop_invalid=drop_invalid, name=name)
    xs = data.x
    notes: list[str] = []
    p_value = math.nan
    n_boot = 0

    # ---------------------------------------------------------------- range selection
    if isinstance(xmax, str) and xmax.lower() == "auto":
        from aekit.fit.range import widest_range

        r = widest_range(xs, discrete=discrete, p_threshold=p_threshold, n_sims=n_sims,
                         min_tail=min_tail, rng=rng, progress=progress)
        lo, hi = r.xmin, r.xmax
        p_value, n_boot = r.p_value, n_sims
        range_words = (f"widest range with Monte Carlo p >= {p_threshold:g} "
                       f"({r.n_tested} ranges tested, Deluca-Corral)")
        xmin_mode = "dc"
    else:
        hi = np.inf if xmax is None or (isinstance(xmax, str) and xmax.lower() == "none") \
            else check_bound(xmax, "xmax", discrete=discrete)
        if isinstance(xmin, str):
            if xmin.lower() != "auto":
                raise ParameterError(f"xmin: expected a number, 'auto' or None, got {xmin!r}")
            from aekit.fit.xmin import scan_xmin

            sel = xs[xs <= hi]
            if sel.size < min_tail:
                raise FitError(f"{name}: only {sel.size} values <= xmax={hi:g}; "
                               f"need min_tail={min_tail}")
            sc = scan_xmin(sel, discrete=discrete, xmax=hi, min_tail=min_tail, ks=ks)
            lo = sc.xmin
            range_words = f"xmin by exact KS scan over {sc.n_candidates} candidates"
            xmin_mode = "auto"
        else:
            lo = float(xs[0]) if xmin is None else check_bound(xmin, "xmin", discrete=discrete)
            range_words = "xmin = smallest value" if xmin is None else "xmin given"
            xmin_mode = "fixed"
        if lo > xs[-1]:
            raise FitError(f"xmin={lo:g} is above the largest value of {name} ({xs[-1]:g})")
        if hi <= lo:
            raise FitError(f"xmax={hi:g} must be above xmin={lo:g}")

    law = Law(bool(discrete), float(lo), float(hi))
    tail = xs[(xs >= lo) & (xs <= hi)]
    n_tail = int(tail.size)
    if n_tail < min_tail:
        raise FitError(
            f"{name}: only {n_tail} value(s) in [{lo:g}, {hi:g}]; need min_tail={min_tail}"
        )
    if tail[0] == tail[-1]:
        raise FitError(f"{name}: all {n_tail} values in the range are equal ({tail[0]:g}); "
                       "no exponent can be fitted")

    # ------------------------------------------------------------------------ the fit
    wbar = float(np.mean(np.log(tail / lo)))
    alpha = float(law.solve(np.array(wbar)))
    if discrete:
        from aekit.fit._laws import require_root_inside

        require_root_inside(alpha, name)
    sigma = float(sigma_from_alpha(law, np.array(alpha), n_tail))
    ci_lo, ci_hi, ci_method = interval_from_wbar(law, np.array(wbar), np.array(alpha),
                                                 np.array(n_tail), ci_level)
    loglik = float(np.sum(law.loglik_points(alpha, tail)))
    ks_obs = ks_distance(law, alpha, tail)

    if not law.truncated:
        # Is the largest value plausible under the untruncated law? (the maximum test of
        # Aban, Meerschaert & Panorska 2006): P(max <= observed) = F(max)^n
        f_max = float(law.cdf(alpha, np.array(tail[-1])))
        p_max = math.exp(n_tail * math.log(f_max)) if f_max > 0 else 0.0
        if p_max < _TRUNCATION_P:
            notes.append(
                f"the largest value {tail[-1]:.4g} is improbably small for an untruncated "
                f"power law with alpha = {alpha:.3f} (P = {p_max:.1e}): the data look "
                "upper-truncated; fit with xmax (a number or 'auto')"
            )
        if alpha < 1.5:
            notes.append(
                f"alpha = {alpha:.3f} is close to 1, where an untruncated law is barely "
                "normalisable and exponent-1 data fitted without xmax come out at 1.4-2.0: "
                "consider a truncated fit"
            )

    if bootstrap and xmin_mode != "dc":
        n_boot = int(bootstrap)
        if xmin_mode == "auto":
            p_value, _ = semiparametric_pvalue(xs, law, alpha, n_tail, ks_obs, n_boot, rng,
                                               min_tail=min_tail, ks_convention=ks,
                                               progress=progress)
        else:
            p_value, _ = parametric_pvalue(law, alpha, n_tail, ks_obs, n_boot, rng, progress)

    for note in notes:
        warnings.warn(note, FitWarning, stacklevel=2)

    kind = "discrete" if discrete else "continuous"
    trunc = "truncated" if law.truncated else "untruncated"
    method = f"{kind} {trunc} power-law MLE; {range_words}; {ci_method} interval"
    if n_boot:
        method += f"; GoF p from {n_boot} {'Monte Carlo' if xmin_mode == 'dc' else 'bootstrap'}"
    ref = None if reference is None else compare_reference(alpha, sigma, reference,
                                                           reference_err)
    return PowerLawFit(
        alpha=alpha, sigma=sigma, ci_low=float(ci_lo), ci_high=float(ci_hi),
        ci_level=float(ci_level), xmin=float(lo), xmax=float(hi), n=int(xs.size),
        n_tail=n_tail, discrete=bool(discrete), method=method, p_value=float(p_value),
        ks=float(ks_obs), loglik=loglik, n_dropped=data.n_dropped, filter_note=data.note,
        reference=ref, ci_method=ci_method, n_bootstrap=n_boot, notes=tuple(notes),
    )
