"""``write_report``: the run, activity, distributions, exponents, waveforms and truth of one
processed run as HTML (self-contained) + report.json + PNG figures next to it."""

from __future__ import annotations

import datetime as _dt
import os
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from aekit.errors import AekitError, OutputError
from aekit.report import analysis, figures
from aekit.report.html import Section, esc, figure_html, fmt, mapping_table, render_page
from aekit.report.html import table_html as _table
from aekit.report.run import Run, load_run
from aekit.tables import atomic_path, write_json

__all__ = ["build_report", "write_report"]


# -- load curve ---------------------------------------------------------------------------


def _col(df: pd.DataFrame, names: tuple[str, ...]) -> str | None:
    for n in names:
        if n in df:
            return n
    return None


_STRAIN = ("strain", "eps")
_FORCE = ("force_n", "force", "force_N", "F")
_TIME = ("time_s", "time", "t")
#: Free parameters of the load-curve fit (cdm.fit_curve).
CURVE_FREE = ("eps_d", "K", "beta", "E0")
#: Strain window of the constitutive power-law exponent (the paper's F ~ eps^2.6).
POWER_WINDOW = (0.005, 0.05)
#: Largest number of load-curve points given to cdm.fit_curve.
FIT_POINTS = 300


def _curve_fit(eps: np.ndarray, force: np.ndarray) -> tuple[np.ndarray | None, dict[str, Any]]:
    """Fit the cdm model to a load curve; return the fitted force on ``eps`` and a summary."""
    try:
        import cdm
    except ImportError as exc:
        return None, {"error": f"cdm unavailable ({exc})"}
    if not hasattr(cdm, "fit_curve"):
        return None, {"error": "cdm.fit_curve not available"}
    try:
        # E0 free as well: it sets the force scale of a sample whose N0 differs from the preset
        res = cdm.fit_curve(eps, force, free=CURVE_FREE)
    except AekitError as exc:
        return None, {"error": str(exc)}
    info: dict[str, Any] = dict(res.to_dict())
    resid = np.asarray(res.residuals, dtype=float)
    # the model at the data points is force - residuals (exactly what was fitted)
    model = force - resid if resid.shape == force.shape else None
    return model, info


def _strain_panel(run: Run, fit_curve: bool = True) -> tuple[dict[str, Any] | None, dict[str, Any]]:
    """Arrays of the strain figure and a JSON summary, or (None, reason)."""
    a = run.activity
    if a is None or a.empty or "cumulative_energy_eu" not in a:
        return None, {"reason": "no activity table"}
    a = a.sort_values("window_start_s")
    t_edges = np.r_[a["window_start_s"].to_numpy(dtype=float)[:1],
                    a["window_end_s"].to_numpy(dtype=float)]
    cum = np.r_[0.0, a["cumulative_energy_eu"].to_numpy(dtype=float)]
    load = run.load
    strain = None
    ls = lf = None
    if load is not None and not load.empty:
        sc, fc, tc = _col(load, _STRAIN), _col(load, _FORCE), _col(load, _TIME)
        if sc is not None and fc is not None:
            ls = load[sc].to_numpy(dtype=float)
            lf = load[fc].to_numpy(dtype=float)
        if sc is not None and tc is not None:
            # strain at the window edges, where the cumulative energy is known
            strain = np.interp(t_edges, load[tc].to_numpy(dtype=float),
                               load[sc].to_numpy(dtype=float))
    if strain is None and "strain" in a and a["strain"].notna().any():
        # activity strain is at the window centres: extend linearly to the edges
        strain = np.interp(t_edges, 0.5 * (t_edges[:-1] + t_edges[1:]),
                           a["strain"].to_numpy(dtype=float))
    if strain is None:
        return None, {"reason": "no load curve given"}
    info: dict[str, Any] = {"strain_max": float(np.nanmax(strain))}
    model = None
    if ls is not None:
        good = np.isfinite(ls) & np.isfinite(lf)
        ls, lf = ls[good], lf[good]
        info["force_max_n"] = float(np.max(lf)) if lf.size else None
        w = (ls >= POWER_WINDOW[0]) & (ls <= POWER_WINDOW[1]) & (lf > 0)
        if w.sum() >= 5:
            slope = np.polyfit(np.log(ls[w]), np.log(lf[w]), 1)[0]
            info["force_power_exponent"] = {"window": list(POWER_WINDOW), "exponent": slope,
                                            "n": int(w.sum())}
        # machines log thousands of points: fit on at most FIT_POINTS of them (fit time)
        sub = np.unique(np.linspace(0, ls.size - 1, min(ls.size, FIT_POINTS)).astype(int))
        model, info["curve_fit"] = _curve_fit(ls[sub], lf[sub]) if fit_curve else (None, {})
    return {
        "strain": strain,
        "cumulative_energy": cum,
        "load_strain": ls,
        "load_force": lf,
        "fit_strain": ls[sub] if model is not None else None,
        "fit_force": model,
    }, info


# -- words --------------------------------------------------------------------------------


def _strain_words(info: dict[str, Any]) -> str:
    parts = []
    pw = info.get("force_power_exponent")
    if pw:
        parts.append(f"Force against strain over [{pw['window'][0]:g}, {pw['window'][1]:g}]: "
                     f"F ∝ ε^{pw['exponent']:.2f} (least squares in log-log, {pw['n']} "
                     "points; the paper reports 2.6).")
    cf = info.get("curve_fit") or {}
    if cf.get("error"):
        parts.append(f"Model fit of the load curve not made: {esc(cf['error'])}.")
    elif cf:
        vals = ", ".join(f"{k} = {fmt(v)} ± {fmt(cf['stderr'].get(k))}"
                         for k, v in cf.get("values", {}).items())
        ok = "" if cf.get("success", True) else " (the optimiser did not report success)"
        parts.append(f"cdm.fit_curve ({esc(cf.get('form', ''))} form): {esc(vals)}; rms "
                     f"residual {fmt(cf.get('rms_n'))} N over {cf.get('n')} points{ok}.")
    return "<p>" + " ".join(parts) + "</p>" if parts else ""


def exponent_words(df: analysis.DistributionFit, quantity: str,
                   ref_text: str = "the paper's δ") -> str:
    """One paragraph (HTML) on a fit: exponent, interval, range, reference, p-value, models."""
    if df.fit is None:
        return f"<p class=\"bad\">No power-law fit of the {esc(quantity)}: {esc(df.error)}</p>"
    f = df.fit
    d = df.to_dict()
    fd = d["fit"]
    level = fd.get("ci_level", fd.get("confidence", 0.68))
    ref = d["reference"]
    unit = esc(df.unit)
    xmax = fd.get("xmax")
    rng = (f"[{fmt(f.xmin)}, {fmt(xmax)}] {unit}" if xmax not in (None, "inf")
           else f"[{fmt(f.xmin)}, ∞) {unit}")
    cons = ref.get("consistent")
    cls, word = ("ok", "consistent") if cons else ("bad", "not consistent")
    parts = [
        f"<p class=\"headline\">Exponent of the {esc(quantity)}: <b>{f.alpha:.3f}</b> "
        f"± {f.sigma:.3f} ({100 * float(level):.0f} % interval [{f.ci_low:.3f}, "
        f"{f.ci_high:.3f}]), fitted on {rng} to {f.n_tail} of {f.n} values"
        f"{' (discrete)' if fd.get('discrete') else ''}. Against {esc(ref_text)} = "
        f"{fmt(ref['delta'])} ± {fmt(ref['err'])}: z = {float(ref['z']):+.2f}, "
        f"<span class=\"{cls}\">{word}</span>.</p>"
    ]
    p = fd.get("p_value")
    if p is None or (isinstance(p, float) and not np.isfinite(p)):
        parts.append("<p>Goodness of fit: no bootstrap p-value was computed.</p>")
    else:
        verdict = ("a power law on this range is not rejected" if float(p) >= 0.1
                   else "a power law on this range is rejected at the 10 % level")
        nb = fd.get("bootstrap", fd.get("n_bootstrap"))
        nb_txt = f" from {nb} bootstrap replicates" if nb else ""
        parts.append(f"<p>Goodness of fit: p = {float(p):.3f}{esc(nb_txt)} — {verdict}.</p>")
    cmp = d.get("comparison")
    if cmp:
        pref = cmp.get("preferred")
        reason = cmp.get("reason") or ""
        head = f"preferred model: <b>{esc(pref)}</b>. " if pref else ""
        parts.append(f"<p>Model comparison: {head}{esc(reason)}</p>")
    for w in d.get("warnings", []):
        parts.append(f"<p class=\"bad\">Fit warning: {esc(w)}</p>")
    if df.dropped:
        parts.append(f"<p class=\"note\">{df.dropped} non-positive or non-finite value(s) of "
                     f"{esc(df.column)} were left out.</p>")
    return "\n".join(parts)


def _fit_table(df: analysis.DistributionFit) -> str:
    if df.fit is None:
        return ""
    fd = df.to_dict()["fit"]
    keys = [k for k in ("alpha", "sigma", "ci_low", "ci_high", "xmin", "xmax", "n", "n_tail",
                        "discrete", "method", "p_value", "loglik") if k in fd]
    return _table(((k, fd[k]) for k in keys), ("fit field", "value"), ident=f"fit-{df.name}")


# -- the report ---------------------------------------------------------------------------


def _fig(name: str, fig: Any, stem: Path, made: dict[str, Path]) -> Path:
    path = figures.save_png(fig, stem.parent / f"{stem.name}_{name}.png")
    made[name] = path
    return path


def build_report(
    run: Run,
    output_html: str | os.PathLike[str],
    *,
    n_waveforms: int = 4,
    bootstrap: int = 200,
    seed: int | None = 0,
    fit_options: dict[str, Any] | None = None,
    picker: str | None = None,
    title: str | None = None,
    fit_curve: bool = True,
) -> dict[str, Any]:
    """Write the report of ``run`` (HTML, JSON, PNGs) and return the JSON content.

    See :func:`write_report` for the parameters.
    """
    out = Path(output_html)
    if out.suffix.lower() not in (".html", ".htm"):
        raise OutputError(f"{out}: report file must end in .html")
    if out.exists() and out.is_dir():
        raise OutputError(f"{out}: is a directory")
    stem = out.with_suffix("")
    made: dict[str, Path] = {}
    notes = list(run.notes)
    sections: list[Section] = []
    fopts = {"xmin": "auto", "xmax": "auto", **(fit_options or {})}
    ref, ref_err = analysis.REFERENCE, analysis.REFERENCE_ERR
    main_opts = {**fopts, "bootstrap": bootstrap, "seed": seed}
    report: dict[str, Any] = {
        "aekit_version": _version(),
        "created_utc": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "outdir": str(run.outdir),
        "html": str(out),
    }

    # the run
    counts = run.counts()
    settings = run.summary.get("settings", {}) or {}
    report["run"] = {"inputs": run.inputs, "settings": settings, "counts": counts}
    body = [_table([[counts[k] for k in ("files", "hits", "events", "failures")]],
                   ("files", "hits", "events", "failures"), ident="counts")]
    extra = {k: run.summary[k] for k in ("backend", "workers", "elapsed_s", "run_t0_ns")
             if k in run.summary}
    if extra:
        report["run"].update(extra)
        body.append("<p class=\"note\">" + esc("; ".join(f"{k} {fmt(v)}"
                                                           for k, v in extra.items())) + "</p>")
    body.append("<h3>Inputs</h3><ul>" + "".join(f"<li><code>{esc(p)}</code></li>"
                                                  for p in run.inputs[:50]) + "</ul>"
                if run.inputs else "<p class=\"note\">No summary.json: inputs unknown.</p>")
    if len(run.inputs) > 50:
        body.append(f"<p class=\"note\">... and {len(run.inputs) - 50} more.</p>")
    if settings:
        body.append("<h3>Settings</h3>" + mapping_table(
            {k: v for k, v in settings.items()} if isinstance(settings, dict) else {},
            ident="settings"))
    if not run.failures.empty:
        fl = run.failures.head(20)
        body.append("<h3>Failures</h3>" + _table(fl.itertuples(index=False), list(fl.columns),
                                                 ident="failures"))
        report["run"]["failures"] = fl.astype(str).to_dict(orient="records")
    else:
        body.append("<p>No input failed.</p>")
    sections.append(Section("run", "The run", "\n".join(body)))

    # activity
    act = run.activity
    fig = figures.activity_figure(act)
    _fig("activity", fig, stem, made)
    body = [figure_html("activity", made["activity"],
                        "Hits and events per window, summed hit energy per window (eu = 1e-14 "
                        "V² s) and cumulative energy against time.")]
    if act is not None and not act.empty:
        win = float(np.median(act["window_end_s"] - act["window_start_s"]))
        report["activity"] = {
            "windows": len(act),
            "window_s": win,
            "duration_s": float(act["window_end_s"].max() - act["window_start_s"].min()),
            "total_energy_eu": float(act["energy_eu"].sum()),
            "max_hits_per_window": int(act["n_hits"].max()),
        }
        body.insert(0, f"<p>{len(act)} windows of {win:g} s; total energy "
                       f"{fmt(report['activity']['total_energy_eu'])} eu.</p>")
    panel, sinfo = _strain_panel(run, fit_curve)
    report["strain"] = sinfo
    if panel is not None:
        _fig("strain", figures.strain_figure(**panel), stem, made)
        cap = "Cumulative AE energy against strain"
        if panel["load_force"] is not None:
            cap += ", with the measured force-strain curve"
            cap += " and its cdm.fit_curve fit." if panel["fit_force"] is not None else "."
        body.append(figure_html("strain", made["strain"], cap))
        body.append(_strain_words(sinfo))
    sections.append(Section("activity", "Activity", "\n".join(body)))

    # distributions
    events = run.events
    src, src_name = (events, "events") if not events.empty else (run.hits, "hits")
    amp = analysis.fit_column(src, "amplitude_v", name="amplitude", table=src_name, unit="V",
                              **main_opts)
    # δ is the paper's amplitude exponent; with E ∝ A² the same law has energy exponent
    # (δ + 1) / 2, which is the right reference for the energy fit
    e_ref = (ref + 1) / 2
    energy = analysis.fit_column(src, "energy_eu", name="energy", table=src_name, unit="eu",
                                 **{**main_opts, "reference": e_ref,
                                    "reference_err": ref_err / 2})
    # secondary fits (all hits, the truth) on the range chosen for the events' amplitudes:
    # the same range compares like with like, and a fixed range is fast on many hits
    same_range = ({"xmin": float(amp.fit.xmin),
                   "xmax": float(amp.fit.xmax) if np.isfinite(amp.fit.xmax) else None}
                  if amp.fit is not None else fopts)
    same_range = {**(fit_options or {}), **same_range, "bootstrap": 0}
    hit_amp = None
    if src_name == "events" and not run.hits.empty:
        hit_amp = analysis.fit_column(run.hits, "amplitude_v", name="hit_amplitude",
                                      table="hits", unit="V", compare=False, **same_range)
    refs = {"amplitude": "the paper's δ",
            "energy": "the energy exponent (δ + 1)/2 implied by the paper's δ for E ∝ A²"}
    for dfit, qty, label, db in ((amp, "peak amplitude", "amplitude", True),
                                 (energy, "energy", "energy", False)):
        report[label] = dfit.to_dict()
        fig = figures.distribution_figure(dfit.values, dfit.fit, quantity=qty, unit=dfit.unit,
                                          db_axis=db)
        _fig(label, fig, stem, made)
        what = "largest channel per event" if src_name == "events" else "all hits"
        body = [exponent_words(dfit, f"{qty} ({what})", refs[label]),
                figure_html(label, made[label],
                            f"{qty.capitalize()} ({what}, {dfit.unit}): log-binned density and "
                            "complementary CDF; the fitted law is drawn on the fitted range "
                            "(shaded), scaled by the fraction of values in it."),
                _fit_table(dfit)]
        sections.append(Section(label, f"{qty.capitalize()} distribution", "\n".join(body)))

    # truth (synthetic runs)
    matched = None
    true_fit = None
    if run.truth is not None and not run.truth.empty:
        try:
            tsum, matched = analysis.truth_comparison(run.hits, events, run.truth)
        except KeyError as exc:
            tsum = {"error": f"truth table lacks column {exc}"}
        report["truth"] = {"path": str(run.truth_path), **tsum}
        if matched is not None:
            tev = analysis.true_event_amplitudes(run.truth)
            true_fit = analysis.fit_column(tev, "amplitude_v", name="true_amplitude",
                                           table="truth", unit="V", compare=False,
                                           **same_range)
            report["truth"]["amplitude_true_fit"] = true_fit.to_dict()
            rec_a = amp.fit.alpha if amp.fit is not None else None
            tru_a = true_fit.fit.alpha if true_fit.fit is not None else None
            if rec_a is not None and tru_a is not None:
                comb = float(np.hypot(amp.fit.sigma, true_fit.fit.sigma))
                report["truth"]["exponent"] = {
                    "recovered": rec_a, "true": tru_a, "difference": rec_a - tru_a,
                    "z": (rec_a - tru_a) / comb if comb > 0 else None,
                }

    # exponents
    rows = [(f"{src_name}: peak amplitude", amp.fit), (f"{src_name}: energy", energy.fit)]
    if hit_amp is not None:
        rows.append(("hits: peak amplitude", hit_amp.fit))
        report["hit_amplitude"] = hit_amp.to_dict()
    if true_fit is not None:
        rows.append(("truth: event peak amplitude", true_fit.fit))
    # a synthetic run from the cdm catalog: the model's size law D(s) = 1/s has exponent 1
    model = 1.0 if true_fit is not None else None
    _fig("exponents", figures.exponent_figure(rows, model_value=model), stem, made)
    sections.append(Section("exponents", "Exponents against δ = 1.15", figure_html(
        "exponents", made["exponents"],
        "Fitted exponents with their intervals; the grey band is the paper's amplitude "
        "exponent δ = 1.15 ± 0.05 (compressed glass beads, Hidalgo et al.). Energies E ∝ A² "
        "of a δ law have exponent (δ + 1)/2 = 1.075, the reference of the energy row.")))

    # waveforms
    from aekit.report.waveforms import example_waveforms

    # re-pick as the run picked (its picker and options are in summary.json)
    rs = run.summary.get("settings", {}) if isinstance(run.summary, dict) else {}
    rs = rs if isinstance(rs, dict) else {}
    w_picker = picker if picker is not None else rs.get("picker")
    w_opts = rs.get("picker_options") if w_picker == rs.get("picker") else None
    waves, wnotes = example_waveforms(run.hits, n=n_waveforms, matched=matched,
                                      picker=w_picker,
                                      picker_options=w_opts if isinstance(w_opts, dict) else None)
    notes.extend(wnotes)
    _fig("waveforms", figures.waveforms_figure(waves), stem, made)
    report["waveforms"] = [{k: v for k, v in w.items() if k not in ("data", "title")}
                           for w in waves]
    wbody = [figure_html("waveforms", made["waveforms"],
                         "Example records (spread over the amplitude range) with the onset "
                         "re-picked by aekit.pick, the onset of the processed hit and, for "
                         "synthetic runs, the true arrival.")]
    wbody += [f"<p class=\"note\">{esc(n)}</p>" for n in wnotes]
    sections.append(Section("waveforms", "Example waveforms", "\n".join(wbody)))

    if matched is not None:
        t = report["truth"]
        _fig("truth", figures.truth_figure(matched), stem, made)
        oe, ar = t["onset_error_us"], t["amplitude_ratio"]
        rows_t = [
            ("true arrivals recorded", t["arrivals_recorded"]),
            ("matched to a hit (within ± %g µs)" % (t["tolerance_s"] * 1e6),
             t["arrivals_matched"]),
            ("matched fraction", t["matched_fraction"]),
            ("hits matching no true arrival", t["hits_unmatched"]),
            ("onset error |median| / p90 (µs)",
             f"{fmt(oe['median_abs'])} / {fmt(oe['p90_abs'])}"),
            ("recovered / true amplitude: median [p10, p90]",
             f"{fmt(ar['median'])} [{fmt(ar['p10'])}, {fmt(ar['p90'])}]"),
            ("events: true (recorded) / found", f"{t['events_true']} / {t['events_found']}"),
        ]
        if "exponent" in t:
            e = t["exponent"]
            rows_t.append(("amplitude exponent: recovered / true (z)",
                           f"{e['recovered']:.3f} / {e['true']:.3f} ({fmt(e['z'], 2)})"))
        body = [_table(rows_t, ("quantity", "value"), ident="truth-table"),
                figure_html("truth", made["truth"],
                            "Recovered against true values: onset error of the matched hits "
                            "and their peak amplitude against the true amplitude at the "
                            "sensor."),
                f"<p class=\"note\">Truth: <code>{esc(run.truth_path)}</code></p>"]
        sections.append(Section("truth", "Recovered against true values", "\n".join(body)))
    elif "truth" in report:
        sections.append(Section("truth", "Recovered against true values",
                                f"<p class=\"bad\">{esc(report['truth'].get('error'))}</p>"))

    if notes:
        sections.append(Section("notes", "Notes", "<ul>" + "".join(
            f"<li>{esc(n)}</li>" for n in notes) + "</ul>"))
    report["notes"] = notes
    report["figures"] = {k: v.name for k, v in made.items()}
    json_path = stem.parent / f"{stem.name}.json"
    report["json"] = str(json_path)
    page = render_page(
        title or f"aekit report — {run.outdir.name}",
        f"{counts['hits']} hits, {counts['events']} events from {counts['files']} file(s); "
        f"written {report['created_utc']} by aekit {report['aekit_version']}",
        sections,
        f"Generated by aekit {report['aekit_version']} from {run.outdir}. Figures are also "
        f"saved next to this file; the numbers are in {json_path.name}.",
    )
    write_json(report, json_path)
    with atomic_path(out) as tmp:
        tmp.write_text(page, encoding="utf-8")
    return report


def _version() -> str:
    from aekit import __version__

    return __version__


def write_report(
    outdir: str | os.PathLike[str],
    output_html: str | os.PathLike[str],
    *,
    truth: str | os.PathLike[str] | bool | None = None,
    load: str | os.PathLike[str] | None = None,
    n_waveforms: int = 4,
    bootstrap: int = 200,
    seed: int | None = 0,
    fit_options: dict[str, Any] | None = None,
    picker: str | None = None,
    title: str | None = None,
    fit_curve: bool = True,
) -> Path:
    """Write the report of a processed run.

    Parameters
    ----------
    outdir : path-like
        Directory written by ``aekit process`` (hits.parquet, events.parquet, activity.csv,
        failures.csv, summary.json).
    output_html : path-like
        The HTML file (self-contained). ``<stem>.json`` and ``<stem>_<figure>.png`` are
        written next to it.
    truth : path-like, bool or None
        Truth table of a synthetic run; None looks for truth.parquet next to the inputs
        recorded in summary.json; False ignores any truth.
    load : path-like, optional
        Load curve CSV (time, strain or displacement, force); default: the one recorded in
        the run's settings.
    n_waveforms : int
        Number of example waveforms shown.
    bootstrap : int
        Bootstrap replicates of the goodness-of-fit p-value of the amplitude and energy fits
        (0: none).
    seed : int, optional
        Seed of the bootstrap.
    fit_options : dict, optional
        Passed to :func:`aekit.fit.fit_power_law` (default ``xmin="auto", xmax="auto"``).
    picker : str, optional
        Picker of the re-picked example waveforms (default: the library default).
    title : str, optional
    fit_curve : bool
        Fit the cdm model to the load curve (cdm.fit_curve, free eps_d, K, beta, E0).

    Returns
    -------
    Path
        The HTML file written.
    """
    run = load_run(outdir, truth=truth, load=load)
    build_report(run, output_html, n_waveforms=n_waveforms, bootstrap=bootstrap, seed=seed,
                 fit_options=fit_options, picker=picker, title=title, fit_curve=fit_curve)
    return Path(output_html)
