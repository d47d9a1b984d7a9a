"""The numbers of a report: power-law fits of a column, and recovered against true values.

Fits go through :func:`aekit.fit.fit_power_law` and :func:`aekit.fit.compare_alternatives`
(the project's MLE); a fit that cannot be made is recorded with its reason instead of
stopping the report, because a report of a run with too few events is still useful.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from aekit.errors import AekitError

__all__ = [
    "DistributionFit",
    "fit_column",
    "match_truth",
    "reference_check",
    "truth_comparison",
]

#: The paper's measured amplitude exponent and its error (Hidalgo et al.).
REFERENCE = 1.15
REFERENCE_ERR = 0.05


@dataclass
class DistributionFit:
    """A fitted distribution of one table column.

    Attributes
    ----------
    name : str
        Short label (e.g. ``"amplitude"``).
    table, column, unit : str
        Where the values came from and their unit.
    values : ndarray
        The positive finite values that were fitted (others dropped, counted in ``dropped``).
    fit : PowerLawFit or None
        The fit, or None when it could not be made (``error`` says why).
    comparison : object or None
        Result of ``compare_alternatives`` (``preferred``, ``reason``), when available.
    """

    name: str
    table: str
    column: str
    unit: str
    values: np.ndarray
    dropped: int = 0
    fit: Any = None
    comparison: Any = None
    error: str | None = None
    comparison_error: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (fit fields, reference check, comparison in words)."""
        out: dict[str, Any] = {
            "table": self.table,
            "column": self.column,
            "unit": self.unit,
            "n_values": int(self.values.size),
            "n_dropped": int(self.dropped),
        }
        if self.fit is None:
            out["fit"] = None
            out["error"] = self.error
            return out
        d = dict(self.fit.to_dict())
        out["fit"] = d
        out["reference"] = reference_check(self.fit, d)
        if self.comparison is not None:
            out["comparison"] = _comparison_dict(self.comparison)
        elif self.comparison_error:
            out["comparison"] = {"preferred": None, "reason": self.comparison_error}
        out.update(self.extra)
        return out


def _comparison_dict(cmp: Any) -> dict[str, Any]:
    d = dict(cmp.to_dict()) if hasattr(cmp, "to_dict") else {}
    d.setdefault("preferred", getattr(cmp, "preferred", None))
    d.setdefault("reason", getattr(cmp, "reason", None))
    return d


def reference_check(
    fit: Any,
    d: dict[str, Any] | None = None,
    reference: float = REFERENCE,
    reference_err: float = REFERENCE_ERR,
) -> dict[str, Any]:
    """Compare a fitted exponent with the reference delta.

    Uses the fit's own reference block when it has one; otherwise z = (alpha - delta) /
    sqrt(sigma^2 + err^2) and "consistent" when |z| <= 2 (two standard errors).
    """
    d = d if d is not None else dict(fit.to_dict())
    ref = d.get("reference")
    if isinstance(ref, dict) and "z" in ref:
        out = dict(ref)
    else:
        alpha, sigma = float(fit.alpha), float(fit.sigma)
        z = (alpha - reference) / math.hypot(sigma, reference_err)
        out = {"delta": reference, "err": reference_err, "z": z, "consistent": abs(z) <= 2.0}
    out.setdefault("delta", reference)
    out.setdefault("err", reference_err)
    return out


def positive_finite(values: Any) -> tuple[np.ndarray, int]:
    """Return the positive finite values of ``values`` (float64) and how many were dropped."""
    x = np.asarray(values, dtype=float).ravel()
    keep = np.isfinite(x) & (x > 0)
    return x[keep], int(x.size - keep.sum())


def fit_column(
    df: pd.DataFrame,
    column: str,
    *,
    name: str | None = None,
    table: str = "",
    unit: str = "",
    discrete: bool = False,
    compare: bool = True,
    **options: Any,
) -> DistributionFit:
    """Fit a power law to the positive finite values of ``df[column]``.

    Parameters
    ----------
    df : DataFrame
    column : str
        Column to fit (e.g. ``"amplitude_v"`` in V, ``"energy_eu"`` in eu).
    discrete : bool
        Integer-valued data (e.g. avalanche sizes).
    compare : bool
        Also compare with the alternative distributions (exponential, lognormal, ...).
    **options
        Passed to :func:`aekit.fit.fit_power_law` (xmin, xmax, bootstrap, seed, ...).

    Returns
    -------
    DistributionFit
        With ``fit`` None and ``error`` set when no fit can be made.
    """
    raw = df[column] if column in df else pd.Series(dtype=float)
    x, dropped = positive_finite(raw)
    res = DistributionFit(
        name=name or column, table=table, column=column, unit=unit, values=x, dropped=dropped
    )
    if column not in df:
        res.error = f"{table or 'table'} has no column {column!r}"
        return res
    try:
        from aekit.fit import compare_alternatives, fit_power_law
    except ImportError as exc:  # the statistics module has not been installed
        res.error = f"aekit.fit unavailable ({exc})"
        return res
    options.setdefault("reference", REFERENCE)
    options.setdefault("name", column)
    options.setdefault("reference_err", REFERENCE_ERR)
    try:
        # the fit's warnings (e.g. "looks upper-truncated") belong in the report, not stderr
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            res.fit = fit_power_law(x, discrete=discrete, **options)
    except AekitError as exc:
        res.error = str(exc)
        return res
    msgs = [str(w.message) for w in caught]
    if msgs:
        res.extra["warnings"] = list(dict.fromkeys(msgs))
    if compare:
        try:
            res.comparison = compare_alternatives(x, res.fit)
        except AekitError as exc:
            res.comparison_error = f"model comparison not possible: {exc}"
    return res


def match_truth(
    hits: pd.DataFrame, truth: pd.DataFrame, *, tolerance_s: float = 200e-6
) -> pd.DataFrame:
    """Match each true arrival to the nearest hit on the same channel.

    Parameters
    ----------
    hits : DataFrame
        Contract hit columns (channel, onset_ns, amplitude_v).
    truth : DataFrame
        Contract truth columns (event_id, channel, arrival_ns, amplitude_v).
    tolerance_s : float
        Largest onset - arrival difference (s) accepted as the same burst.

    Returns
    -------
    DataFrame
        One row per truth row: event_id, channel, arrival_ns, true_amplitude_v, hit_index
        (-1 when unmatched), onset_error_ns, amplitude_v (recovered; NaN when unmatched).
    """
    t_ch = truth["channel"].to_numpy(dtype=np.int64)
    t_ns = truth["arrival_ns"].to_numpy(dtype=np.int64)
    h_ch = hits["channel"].to_numpy(dtype=np.int64)
    h_ns = hits["onset_ns"].to_numpy(dtype=np.int64)
    tol = round(tolerance_s * 1e9)
    idx = np.full(t_ns.size, -1, dtype=np.int64)
    err = np.zeros(t_ns.size, dtype=np.int64)
    # a loop over channels (a handful), vectorised over arrivals within each channel
    for ch in np.unique(t_ch):
        tsel = np.flatnonzero(t_ch == ch)
        hsel = np.flatnonzero(h_ch == ch)
        if hsel.size == 0:
            continue
        order = hsel[np.argsort(h_ns[hsel], kind="stable")]
        hs = h_ns[order]
        pos = np.searchsorted(hs, t_ns[tsel])
        lo = np.clip(pos - 1, 0, hs.size - 1)
        hi = np.clip(pos, 0, hs.size - 1)
        d_lo = np.abs(hs[lo] - t_ns[tsel])
        d_hi = np.abs(hs[hi] - t_ns[tsel])
        best = np.where(d_hi < d_lo, hi, lo)
        e = hs[best] - t_ns[tsel]
        ok = np.abs(e) <= tol
        idx[tsel[ok]] = order[best[ok]]
        err[tsel[ok]] = e[ok]
    amp = np.full(t_ns.size, np.nan)
    matched = idx >= 0
    if "amplitude_v" in hits:
        amp[matched] = hits["amplitude_v"].to_numpy(dtype=float)[idx[matched]]
    return pd.DataFrame(
        {
            "event_id": truth["event_id"].to_numpy() if "event_id" in truth else -1,
            "channel": t_ch,
            "arrival_ns": t_ns,
            "true_amplitude_v": truth["amplitude_v"].to_numpy(dtype=float)
            if "amplitude_v" in truth
            else np.nan,
            "hit_index": idx,
            "onset_error_ns": np.where(matched, err, 0),
            "amplitude_v": amp,
        }
    )


def _recorded(truth: pd.DataFrame) -> pd.DataFrame:
    """Rows of the truth that a recorder stored (a flag column, when the synth writes one)."""
    for col in ("recorded", "triggered"):
        if col in truth:
            return truth[truth[col].astype(bool)]
    return truth


def _q(x: np.ndarray, q: float) -> float | None:
    return float(np.quantile(x, q)) if x.size else None


def truth_comparison(
    hits: pd.DataFrame,
    events: pd.DataFrame,
    truth: pd.DataFrame,
    *,
    tolerance_s: float = 200e-6,
) -> tuple[dict[str, Any], pd.DataFrame]:
    """Recovered against true values of a synthetic run.

    Returns
    -------
    summary : dict
        Arrivals (true, recorded, matched, fraction), onset error (median / p90 absolute, in
        µs, and the median signed error), amplitude ratio recovered/true (median, p10, p90),
        events (true with at least one recorded arrival, found).
    matched : DataFrame
        Output of :func:`match_truth` on the recorded arrivals.
    """
    rec = _recorded(truth)
    m = match_truth(hits, rec, tolerance_s=tolerance_s)
    ok = m["hit_index"].to_numpy() >= 0
    err_us = m["onset_error_ns"].to_numpy()[ok] / 1e3
    ratio = (m["amplitude_v"] / m["true_amplitude_v"]).to_numpy()[ok]
    ratio = ratio[np.isfinite(ratio)]
    n_true_events = int(rec["event_id"].nunique()) if "event_id" in rec else None
    used = m["hit_index"].to_numpy()[ok]
    summary: dict[str, Any] = {
        "tolerance_s": tolerance_s,
        "arrivals_true": len(truth),
        "arrivals_recorded": len(rec),
        "arrivals_matched": int(ok.sum()),
        "matched_fraction": float(ok.mean()) if ok.size else None,
        "hits_unmatched": int(len(hits) - np.unique(used).size),
        "onset_error_us": {
            "median_abs": _q(np.abs(err_us), 0.5),
            "p90_abs": _q(np.abs(err_us), 0.9),
            "median": _q(err_us, 0.5),
        },
        "amplitude_ratio": {
            "median": _q(ratio, 0.5),
            "p10": _q(ratio, 0.1),
            "p90": _q(ratio, 0.9),
        },
        "events_true": n_true_events,
        "events_found": len(events),
    }
    if "event_id" in m and ok.any():
        # events of the truth that have at least one matched arrival
        summary["events_true_detected"] = int(m.loc[ok, "event_id"].nunique())
    return summary, m


def true_event_amplitudes(truth: pd.DataFrame) -> pd.DataFrame:
    """Largest true arrival amplitude (V) per event over the recorded channels."""
    rec = _recorded(truth)
    g = rec.groupby("event_id", sort=True)["amplitude_v"].max()
    return pd.DataFrame({"event_id": g.index.to_numpy(), "amplitude_v": g.to_numpy()})
