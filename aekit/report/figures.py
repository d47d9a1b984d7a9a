"""Figures of a report (matplotlib, no pyplot state: each function returns a Figure).

Figures are built on :class:`matplotlib.figure.Figure` directly, which renders with the Agg
canvas without touching the global backend, so reports can be written from threads, tests
and headless machines. :func:`save_png` writes atomically.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, MultipleLocator, NullFormatter

from aekit.tables import atomic_path

__all__ = [
    "activity_figure",
    "distribution_figure",
    "empirical_ccdf",
    "exponent_figure",
    "log_binned_density",
    "save_png",
    "strain_figure",
    "truth_figure",
    "waveforms_figure",
]

DPI = 100
_C_DATA = "#1f4e79"
_C_FIT = "#c0392b"
_C_REF = "#7f8c8d"


def save_png(fig: Figure, path: str | os.PathLike[str]) -> Path:
    """Write ``fig`` as PNG to ``path`` atomically; return the path."""
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=DPI)
    return path


def _no_data(ax: Any, text: str) -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, color=_C_REF)
    ax.set_xticks([])
    ax.set_yticks([])


# -- activity --------------------------------------------------------------------------------


def activity_figure(activity: pd.DataFrame, *, title: str = "") -> Figure:
    """Hits and events per window, energy per window and cumulative energy against time.

    Parameters
    ----------
    activity : DataFrame
        Contract activity columns (window_start_s, window_end_s, n_hits, n_events, energy_eu,
        cumulative_energy_eu); times in s, energies in eu (1 eu = 1e-14 V^2 s).
    """
    # fixed margins (constrained layout costs a second full draw; see distribution_figure)
    fig = Figure(figsize=(8.0, 7.5))
    fig.subplots_adjust(left=0.11, right=0.97, bottom=0.07, top=0.95, hspace=0.12)
    axs = fig.subplots(3, 1, sharex=True)
    if activity is None or activity.empty:
        for ax in axs:
            _no_data(ax, "no activity table")
        return fig
    a = activity.sort_values("window_start_s")
    t0 = a["window_start_s"].to_numpy(dtype=float)
    t1 = a["window_end_s"].to_numpy(dtype=float)
    width = t1 - t0
    win = float(np.median(width)) if width.size else 30.0
    ax = axs[0]
    ax.bar(t0, a["n_hits"], width=width, align="edge", color=_C_DATA, alpha=0.75,
           label="hits", edgecolor="white", linewidth=0.5)
    if "n_events" in a:
        ax.step(np.r_[t0, t1[-1]], np.r_[a["n_events"].to_numpy(), a["n_events"].iloc[-1]],
                where="post", color=_C_FIT, lw=1.5, label="events")
    ax.set_ylabel(f"count per {win:g} s window")
    ax.legend(loc="upper left")
    ax.set_title(title or f"Activity per {win:g} s window")
    ax = axs[1]
    e = a["energy_eu"].to_numpy(dtype=float)
    ax.bar(t0, np.where(e > 0, e, np.nan), width=width, align="edge", color="#e67e22",
           alpha=0.8, edgecolor="white", linewidth=0.5, label="summed hit energy")
    if np.any(e > 0):
        ax.set_yscale("log")
    ax.set_ylabel("energy per window (eu)")
    ax.legend(loc="upper left")
    ax = axs[2]
    cum = (a["cumulative_energy_eu"].to_numpy(dtype=float) if "cumulative_energy_eu" in a
           else np.cumsum(e))
    ax.plot(np.r_[t0[0], t1], np.r_[0.0, cum], color=_C_DATA, lw=2, label="cumulative energy")
    ax.set_xlabel("time since start of acquisition (s)")
    ax.set_ylabel("cumulative energy (eu)")
    ax.legend(loc="upper left")
    for ax in axs:
        ax.grid(alpha=0.3)
    return fig


def strain_figure(
    strain: np.ndarray,
    cumulative_energy: np.ndarray,
    *,
    load_strain: np.ndarray | None = None,
    load_force: np.ndarray | None = None,
    fit_strain: np.ndarray | None = None,
    fit_force: np.ndarray | None = None,
    fit_label: str = "cdm.fit_curve",
) -> Figure:
    """Cumulative energy (eu) against strain, with the force-strain curve and its model fit.

    Parameters
    ----------
    strain, cumulative_energy : array
        Strain (dimensionless) at each window end and the cumulative energy (eu) there.
    load_strain, load_force : array, optional
        Measured load curve (strain, force in N).
    fit_strain, fit_force : array, optional
        Model curve fitted to the load curve.
    """
    fig = Figure(figsize=(8.0, 4.5))
    fig.subplots_adjust(left=0.1, right=0.88, bottom=0.12, top=0.91)
    ax = fig.subplots()
    ax.plot(strain, cumulative_energy, color=_C_DATA, lw=2, label="cumulative AE energy")
    ax.set_xlabel("strain")
    ax.set_ylabel("cumulative energy (eu)", color=_C_DATA)
    ax.grid(alpha=0.3)
    handles, labels = ax.get_legend_handles_labels()
    if load_strain is not None and load_force is not None:
        ax2 = ax.twinx()
        ax2.plot(load_strain, load_force, color="#555555", lw=1, alpha=0.8,
                 label="measured force")
        if fit_strain is not None and fit_force is not None:
            ax2.plot(fit_strain, fit_force, color=_C_FIT, lw=1.8, ls="--", label=fit_label)
        ax2.set_ylabel("force (N)")
        h2, l2 = ax2.get_legend_handles_labels()
        handles, labels = handles + h2, labels + l2
    ax.legend(handles, labels, loc="upper left")
    ax.set_title("Activity and load against strain")
    return fig


# -- distributions -------------------------------------------------------------------------


def log_binned_density(
    x: np.ndarray, *, per_decade: int = 8, discrete: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Log-binned probability density of positive values.

    Continuous data: geometric bins, density per data unit. Discrete data: bins with integer
    edges [k_i, k_{i+1}), density = probability per integer (counts / (n (k_{i+1} - k_i))),
    so that it compares with a probability mass function; a bin narrower than one integer
    would otherwise inflate the density of the smallest values.

    Returns
    -------
    centers, density, counts : ndarray
        Bin centres (geometric), density (normalised over all ``x``) and counts, for the
        non-empty bins only.
    """
    x = np.asarray(x, dtype=float)
    lo, hi = float(x.min()), float(x.max())
    if hi <= lo:
        hi = lo * 1.001 + 1e-300
    nb = max(3, int(np.ceil(np.log10(hi / lo) * per_decade)))
    if discrete:
        edges = np.unique(np.floor(np.geomspace(lo, hi + 1.0, nb + 1)))
        edges[-1] = max(edges[-1], np.floor(hi) + 1.0)
        counts, _ = np.histogram(x, bins=edges)
        width = np.diff(edges)  # integers per bin
        centers = np.sqrt(edges[:-1] * (edges[1:] - 1.0))
    else:
        edges = np.geomspace(lo, hi * (1 + 1e-12), nb + 1)
        counts, _ = np.histogram(x, bins=edges)
        width = np.diff(edges)
        centers = np.sqrt(edges[:-1] * edges[1:])
    dens = counts / (x.size * width)
    keep = counts > 0
    return centers[keep], dens[keep], counts[keep]


def empirical_ccdf(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distinct values u and P(X >= u) (ties handled: exact for discrete data)."""
    u, c = np.unique(np.asarray(x, dtype=float), return_counts=True)
    ge = (x.size - np.r_[0, np.cumsum(c)[:-1]]) / x.size
    return u, ge


def _fit_range(fit: Any, x: np.ndarray) -> tuple[float, float]:
    xmin = float(getattr(fit, "xmin", np.nan))
    xmax = getattr(fit, "xmax", None)
    xmax = float(xmax) if xmax is not None else np.inf
    if not np.isfinite(xmin):
        xmin = float(x.min())
    return xmin, xmax


def distribution_figure(
    x: np.ndarray,
    fit: Any = None,
    *,
    quantity: str = "peak amplitude",
    unit: str = "V",
    discrete: bool = False,
    db_axis: bool = False,
    note: str = "",
) -> Figure:
    """Log-binned density and complementary CDF of ``x`` with the fitted power law.

    The fitted law is drawn on the fitted range only, scaled by the fraction of the data in
    that range so that it overlays the density and CCDF of all the data; the range is
    shaded. ``db_axis`` adds a top axis in dB_AE (re 1 µV) for amplitudes in volts.
    """
    # fixed margins instead of constrained layout: layout passes redo the many log ticks
    fig = Figure(figsize=(10.0, 4.4))
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.12, top=0.80 if db_axis else 0.9,
                        wspace=0.28)
    ax_d, ax_c = fig.subplots(1, 2)
    x = np.asarray(x, dtype=float)
    if x.size < 2:
        _no_data(ax_d, f"{x.size} value(s): nothing to plot")
        _no_data(ax_c, "")
        return fig
    n = x.size
    c, dens, _ = log_binned_density(x, discrete=discrete)
    ax_d.loglog(c, dens, "o", color=_C_DATA, ms=5, label=f"data, log bins (n = {n})")
    xs, ccdf = empirical_ccdf(x)
    ax_c.loglog(xs, ccdf, drawstyle="steps-post", color=_C_DATA, lw=1.5, label="data")
    if fit is not None:
        xmin, xmax = _fit_range(fit, x)
        hi = min(xmax, float(xs[-1]))
        grid = (np.unique(np.round(np.geomspace(max(xmin, 1), hi, 200)))
                if discrete else np.geomspace(xmin, hi, 200))
        n_tail = int(getattr(fit, "n_tail", np.sum((x >= xmin) & (x <= xmax))))
        n_above = int(np.sum(x > xmax)) if np.isfinite(xmax) else 0
        frac = n_tail / n
        ci = ""
        if getattr(fit, "ci_low", None) is not None:
            ci = f" [{fit.ci_low:.3f}, {fit.ci_high:.3f}]"
        lab = f"power law, exponent {fit.alpha:.3f}{ci}"
        ax_d.loglog(grid, frac * np.asarray(fit.pdf(grid), dtype=float), "-", color=_C_FIT,
                    lw=2, label=lab)
        ax_c.loglog(grid, (n_above + n_tail * np.asarray(fit.ccdf(grid), dtype=float)) / n,
                    "--", color=_C_FIT, lw=2, label=lab)
        for ax in (ax_d, ax_c):
            ax.axvspan(xmin, hi, color=_C_FIT, alpha=0.07,
                       label=f"fitted range ({n_tail} values)")
            ax.axvline(xmin, color=_C_FIT, lw=0.8, ls=":")
            if np.isfinite(xmax):
                ax.axvline(xmax, color=_C_FIT, lw=0.8, ls=":")
    ax_d.set_xlabel(f"{quantity} ({unit})")
    ax_d.set_ylabel("probability per integer" if discrete
                    else f"probability density (1/{unit})")
    ax_d.set_title(f"{quantity}: log-binned density")
    ax_c.set_xlabel(f"{quantity} ({unit})")
    ax_c.set_ylabel(f"P({quantity} ≥ x)")
    ax_c.set_title(f"{quantity}: complementary CDF")
    for ax in (ax_d, ax_c):
        ax.grid(alpha=0.3, which="major")
        ax.legend(loc="lower left", fontsize=8)
        if db_axis:
            top = ax.secondary_xaxis(
                "top",
                functions=(lambda v: 20 * np.log10(np.maximum(v, 1e-300) / 1e-6),
                           lambda d: 1e-6 * 10 ** (np.asarray(d) / 20)),
            )
            top.set_xlabel("dB_AE (re 1 µV)")
            top.xaxis.set_major_locator(MultipleLocator(10))
            top.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:.0f}"))
            top.xaxis.set_minor_formatter(NullFormatter())
    if note:
        fig.suptitle(note, fontsize=9)
    return fig


def exponent_figure(
    rows: Sequence[tuple[str, Any]],
    *,
    reference: float = 1.15,
    reference_err: float = 0.05,
    model_value: float | None = None,
) -> Figure:
    """Fitted exponents with their intervals against the paper's delta = 1.15 +- 0.05.

    Parameters
    ----------
    rows : sequence of (label, fit)
        Fits to show (PowerLawFit with alpha, ci_low, ci_high); None fits are skipped.
    model_value : float, optional
        An exponent implied by the model (e.g. 1 for D(s) = 1/s), drawn as a dotted line.
    """
    rows = [(lab, f) for lab, f in rows if f is not None]
    fig = Figure(figsize=(8.0, 1.4 + 0.6 * max(1, len(rows))), layout="constrained")
    ax = fig.subplots()
    ax.axvspan(reference - reference_err, reference + reference_err, color=_C_REF, alpha=0.25,
               label=f"paper: δ = {reference} ± {reference_err}")
    ax.axvline(reference, color=_C_REF, lw=1)
    if model_value is not None:
        ax.axvline(model_value, color="#27ae60", lw=1.2, ls=":",
                   label=f"model sizes: D(s) ∝ s^(-{model_value:g})")
    for i, (_lab, f) in enumerate(rows):
        lo = float(getattr(f, "ci_low", f.alpha - f.sigma))
        hi = float(getattr(f, "ci_high", f.alpha + f.sigma))
        ax.errorbar([f.alpha], [i], xerr=[[f.alpha - lo], [hi - f.alpha]], fmt="o",
                    color=_C_FIT if i == 0 else _C_DATA, capsize=4, ms=6)
        ax.annotate(f"{f.alpha:.3f} [{lo:.3f}, {hi:.3f}]", (hi, i), xytext=(6, 0),
                    textcoords="offset points", va="center", fontsize=9)
    ax.set_yticks(range(len(rows)), [lab for lab, _ in rows])
    ax.set_ylim(-0.7, len(rows) - 0.3)
    ax.invert_yaxis()
    ax.set_xlabel("power-law exponent (interval as reported by the fit)")
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3, axis="x")
    ax.set_title("Fitted exponents against the paper's amplitude exponent")
    if not rows:
        ax.text(0.5, 0.5, "no fit could be made", ha="center", transform=ax.transAxes)
    return fig


# -- waveforms and truth ------------------------------------------------------------------


def waveforms_figure(waves: Sequence[dict[str, Any]], *, zoom_us: float = 8.0) -> Figure:
    """A few example waveforms with their picks: the whole record and a zoom on the onset.

    Parameters
    ----------
    waves : sequence of dict
        Each with ``data`` (V), ``fs`` (Hz), ``title`` and optional sample positions
        ``pick`` (aekit.pick on this record), ``hit_onset`` (the processed hit's onset),
        ``truth`` (true arrival) and ``threshold_v``.
    zoom_us : float
        Half-width of the zoom window around the onset, µs.
    """
    n = max(1, len(waves))
    height = 2.5 * n + 0.3
    fig = Figure(figsize=(11.0, height))
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.55 / height, top=1 - 0.35 / height,
                        hspace=0.62, wspace=0.15)
    axs = fig.subplots(n, 2, squeeze=False, width_ratios=(2.2, 1))
    if not waves:
        _no_data(axs[0, 0], "no waveform could be read")
        _no_data(axs[0, 1], "")
    marks = (("pick", _C_FIT, "-", "aekit.pick"), ("hit_onset", "#e67e22", "--", "hit onset"),
             ("truth", "#27ae60", ":", "true arrival"))
    for (ax, axz), w in zip(axs, waves, strict=False):
        fs = float(w["fs"])
        y = np.asarray(w["data"], dtype=float) * 1e3
        t = np.arange(y.size) / fs * 1e6
        for a in (ax, axz):
            a.plot(t, y, color=_C_DATA, lw=0.6, label="signal")
            thr = w.get("threshold_v")
            if thr is not None and np.isfinite(thr):
                a.axhline(thr * 1e3, color=_C_REF, lw=0.8, ls=":", label="threshold")
                a.axhline(-thr * 1e3, color=_C_REF, lw=0.8, ls=":")
            for key, color, ls, lab in marks:
                v = w.get(key)
                if v is not None and np.isfinite(v):
                    a.axvline(v / fs * 1e6, color=color, ls=ls, lw=1.4, label=lab)
            a.set_xlabel("time in record (µs)")
            a.grid(alpha=0.3)
        ax.set_ylabel("signal (mV)")
        ax.set_title(w.get("title", ""), fontsize=9)
        ax.legend(loc="upper right", fontsize=7)
        centre = next((w[k] for k in ("truth", "pick", "hit_onset")
                       if w.get(k) is not None and np.isfinite(w[k])), None)
        if centre is not None:
            c_us = centre / fs * 1e6
            axz.set_xlim(c_us - zoom_us, c_us + zoom_us)
            sel = np.abs(t - c_us) <= zoom_us
            if sel.any():
                m = float(np.max(np.abs(y[sel]))) * 1.1 or 1.0
                axz.set_ylim(-m, m)
        axz.set_title(f"onset, ± {zoom_us:g} µs", fontsize=9)
    return fig


def truth_figure(matched: pd.DataFrame, *, alpha_rows: Sequence[tuple[str, Any]] = ()) -> Figure:
    """Recovered against true values: onset errors (µs) and hit against true amplitude (V)."""
    fig = Figure(figsize=(10.0, 4.2))
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.13, top=0.92, wspace=0.25)
    ax_t, ax_a = fig.subplots(1, 2)
    ok = matched["hit_index"].to_numpy() >= 0
    err = matched["onset_error_ns"].to_numpy()[ok] / 1e3
    if err.size:
        lim = max(float(np.quantile(np.abs(err), 0.99)), 1e-3)
        ax_t.hist(np.clip(err, -lim, lim), bins=60, color=_C_DATA, alpha=0.8,
                  label=f"{err.size} matched arrivals")
        ax_t.axvline(0, color=_C_REF, lw=1)
        ax_t.set_xlabel("hit onset − true arrival (µs)")
        ax_t.set_ylabel("number of arrivals")
        ax_t.legend(fontsize=8)
        ax_t.grid(alpha=0.3)
        ta = matched["true_amplitude_v"].to_numpy()[ok]
        ra = matched["amplitude_v"].to_numpy()[ok]
        good = (ta > 0) & (ra > 0)
        ax_a.loglog(ta[good], ra[good], ".", ms=3, color=_C_DATA, alpha=0.5,
                    label="matched arrivals")
        if good.any():
            lo, hi = float(ta[good].min()), float(ta[good].max())
            ax_a.loglog([lo, hi], [lo, hi], color=_C_FIT, lw=1.2, label="recovered = true")
        ax_a.set_xlabel("true amplitude at the sensor (V)")
        ax_a.set_ylabel("recovered hit amplitude (V)")
        ax_a.legend(fontsize=8)
        ax_a.grid(alpha=0.3, which="both")
    else:
        _no_data(ax_t, "no true arrival matched a hit")
        _no_data(ax_a, "")
    ax_t.set_title("Onset error")
    ax_a.set_title("Peak amplitude")
    return fig
