"""The demo: the whole chain on built-in defaults, with known answers.

simulate (cdm, "paper" preset) -> synthesize (Vallen .tradb + truth) -> a load curve from the
model's force law -> process (hits, events, activity) -> fit -> report. Layout of DIR::

    DIR/catalog.parquet        model catalog (cdm.simulate)
    DIR/recordings/            *.tradb, truth.parquet, sensors.csv (aekit.synthesize)
    DIR/load_curve.csv         time_s, strain, force_n (cdm.force + 0.5 % noise)
    DIR/processed/             hits, events (.parquet), activity.csv, failures.csv, summary.json
    DIR/report.html            + report.json and report_*.png
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from aekit.errors import OutputError, ParameterError
from aekit.tables import write_table

__all__ = ["DEMO_DEFAULTS", "DEMO_SYNTH", "dir_size", "headline", "run_demo"]

#: Built-in settings of ``aekit demo`` (the paper preset loaded to eps = 0.1, i.e. 600 s).
DEMO_DEFAULTS: dict[str, Any] = {
    "preset": "paper",
    "eps_max": 0.1,
    "snr_db": 30.0,
    "bootstrap": 100,
    "load_noise": 0.005,
    "load_step_s": 0.5,
}
#: Recorder settings of the demo's synthetic recordings (aekit.synthesize keywords): 5 MHz and
#: 2048-sample records (100 µs pretrigger, 4 burst decay times after it) keep the 3900 events x
#: up to 8 channels near 110 MB; a 40 dB_AE threshold is a typical recorder setting; one file
#: per 500 events keeps each file small enough to read one channel of it for the report.
DEMO_SYNTH: dict[str, Any] = {
    "fs": 5e6,
    "record_samples": 2048,
    "pretrigger_samples": 512,
    "threshold_db": 40.0,
    "events_per_file": 500,
    "overwrite": True,
}
#: N0 of ``aekit demo --small`` (about one tenth of the paper's 784 lines).
SMALL_N0 = 80
#: Disk budget of the demo output.
MAX_BYTES = 200 * 2**20


def dir_size(path: Path) -> int:
    """Total size in bytes of the files under ``path``."""
    return sum(f.stat().st_size for f in Path(path).rglob("*") if f.is_file())


def _load_curve(params: Any, catalog: pd.DataFrame, eps_max: float, *, step_s: float,
                noise: float, seed: int) -> pd.DataFrame:
    """Force-strain-time curve of the model, as a loading machine would record it."""
    import cdm

    eps_ev = catalog["eps"].to_numpy(dtype=float)
    t_ev = catalog["time_s"].to_numpy(dtype=float)
    good = eps_ev > 0
    # the catalog's own strain -> time map (eps = v t / h), so that windows and strain agree
    s_per_eps = float(np.median(t_ev[good] / eps_ev[good])) if good.any() else 6000.0
    t = np.arange(0.0, eps_max * s_per_eps + step_s / 2, step_s)
    eps = t / s_per_eps
    f = np.asarray(cdm.force(params, eps), dtype=float)
    rng = np.random.default_rng(seed)
    f_noisy = f + noise * float(np.nanmax(f)) * rng.standard_normal(f.size)
    return pd.DataFrame({"time_s": t, "strain": eps, "force_n": f_noisy})


def headline(report: dict[str, Any]) -> dict[str, Any]:
    """The demo's headline numbers from a report's JSON content."""
    amp = report.get("amplitude", {}) or {}
    fit = amp.get("fit") or {}
    ref = amp.get("reference") or {}
    out: dict[str, Any] = {
        "events": report.get("run", {}).get("counts", {}).get("events"),
        "hits": report.get("run", {}).get("counts", {}).get("hits"),
        "alpha": fit.get("alpha"),
        "ci_low": fit.get("ci_low"),
        "ci_high": fit.get("ci_high"),
        "sigma": fit.get("sigma"),
        "reference": ref.get("delta"),
        "reference_err": ref.get("err"),
        "z": ref.get("z"),
        "consistent": ref.get("consistent"),
        "fit_error": amp.get("error"),
    }
    truth = report.get("truth") or {}
    if "exponent" in truth:
        out["alpha_true"] = truth["exponent"]["true"]
    if "events_true" in truth:
        out["events_true"] = truth["events_true"]
    return out


def _picker_options(sopts: dict[str, Any]) -> dict[str, Any] | None:
    """The two-step picker calibrated for the synthetic bursts' shape.

    The picker's default calibration is for bursts with an abrupt onset; the synthetic ones
    rise linearly over ``rise_s`` (20 us), and their weak hits (SNR < ~40 dB) were picked
    ~1.3-2 us late. Calibrated on the synthesizer's own burst shape (``rise_kind="linear"``)
    the median delay is corrected at every SNR.
    """
    import inspect

    from aekit.pickers import DEFAULT_PICKER
    from aekit.synth.synthesize import synthesize

    if DEFAULT_PICKER != "two_step":
        return None
    # the burst the synthesizer used: the demo's overrides, else its own defaults
    defaults = {k: v.default for k, v in inspect.signature(synthesize).parameters.items()}
    f0, tau, rise = (float(sopts.get(k, defaults[k])) for k in ("f0_hz", "decay_s", "rise_s"))
    return {"burst": {"f0": f0, "tau": tau, "rise": rise, "rise_kind": "linear"}}


def run_demo(
    out_dir: str | os.PathLike[str],
    *,
    n0: int | None = None,
    seed: int = 1,
    eps_max: float = DEMO_DEFAULTS["eps_max"],
    snr_db: float = DEMO_DEFAULTS["snr_db"],
    bootstrap: int = DEMO_DEFAULTS["bootstrap"],
    synth_options: dict[str, Any] | None = None,
    progress: Callable[[str], None] | None = print,
) -> dict[str, Any]:
    """Run simulate -> synthesize -> process -> fit -> report into ``out_dir``.

    Parameters
    ----------
    out_dir : path-like
        Output directory (created; an existing demo there is overwritten, and recorder files
        left in DIR/recordings by an earlier demo are removed).
    n0 : int, optional
        Number of force lines N0 (default: the preset's 784).
    seed : int
        One seed for the catalog, the recordings, the load-curve noise and the bootstrap.
    eps_max : float
        Final strain of the loading (0.1 = 600 s at 1 mm/min on a 0.1 m sample).
    snr_db : float
        Signal-to-noise ratio of the synthetic recordings, dB.
    bootstrap : int
        Bootstrap replicates of the goodness-of-fit p-values.
    synth_options : dict, optional
        Extra keyword arguments of :func:`aekit.synthesize` (fs, format, ...).
    progress : callable, optional
        Receives one line per step (None: silent).

    Returns
    -------
    dict
        ``report`` (path), ``json`` (path), ``headline`` (numbers), ``timings_s`` (per step),
        ``bytes`` (size of the output).
    """
    import aekit
    import cdm
    from aekit.report.core import build_report
    from aekit.report.run import load_run

    if n0 is not None and n0 < 1:
        raise ParameterError(f"n0: must be >= 1, got {n0}")
    if not eps_max > 0:
        raise ParameterError(f"eps_max: must be > 0, got {eps_max}")
    say = progress or (lambda _msg: None)
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{out}: cannot create the demo directory ({exc.strerror})") from exc
    timings: dict[str, float] = {}
    t_all = time.perf_counter()

    def step(name: str, t0: float, text: str) -> None:
        timings[name] = time.perf_counter() - t0
        say(f"  {text} ({timings[name]:.1f} s)")

    changes = {} if n0 is None else {"N0": int(n0)}
    params = cdm.Params.preset(DEMO_DEFAULTS["preset"], **changes)
    say(f"[1/5] simulate: cdm preset '{DEMO_DEFAULTS['preset']}', N0 = {params.N0}, "
        f"K = {params.K}, loading to strain {eps_max:g}, seed {seed}")
    t0 = time.perf_counter()
    catalog = cdm.simulate(params, eps_max, seed=seed)
    meta = {"params": _params_dict(params), "eps_max": eps_max, "seed": seed}
    write_table(catalog, out / "catalog.parquet", metadata=meta)
    step("simulate", t0, f"{len(catalog)} avalanches -> {out / 'catalog.parquet'}")

    rec = out / "recordings"
    if rec.is_dir():
        # a previous demo in DIR (maybe of another size) must not leave recorder files that
        # 'process' would pick up with the new ones
        for f in rec.iterdir():
            if f.is_file() and f.suffix.lower() in (".tradb", ".mseed"):
                f.unlink()
    say(f"[2/5] synthesize: 8-channel Vallen recordings, {snr_db:g} dB SNR at 7 cm, "
        f"{DEMO_SYNTH['fs'] / 1e6:g} MHz, threshold {DEMO_SYNTH['threshold_db']:g} dB_AE")
    t0 = time.perf_counter()
    sopts = {**DEMO_SYNTH, "log_fn": lambda m: say("  " + m), **(synth_options or {})}
    truth = aekit.synthesize(catalog, rec, snr_db=snr_db, seed=seed, **sopts)
    n_files = sum(1 for f in rec.iterdir() if f.suffix.lower() == ".tradb") if rec.is_dir() else 0
    step("synthesize", t0, f"{len(truth)} true arrivals in {n_files} recorder file(s), "
         f"{dir_size(rec) / 2**20:.1f} MB -> {rec}")
    load = _load_curve(params, catalog, eps_max, step_s=DEMO_DEFAULTS["load_step_s"],
                       noise=DEMO_DEFAULTS["load_noise"], seed=seed)
    load_path = out / "load_curve.csv"
    write_table(load, load_path)

    proc = out / "processed"
    say("[3/5] process: read, pick, measure hits, build events, 30 s activity")
    t0 = time.perf_counter()
    summary = aekit.process([rec], proc, load=load_path,  # progress bar on a terminal
                            picker_options=_picker_options(sopts))
    step("process", t0, f"{summary.n_hits} hits, {summary.n_events} events, "
         f"{summary.n_failed} failed file(s) -> {proc}")

    say(f"[4/5] fit: amplitude and energy exponents ({bootstrap} bootstrap replicates), "
        "load curve with cdm.fit_curve")
    t0 = time.perf_counter()
    run = load_run(proc, truth=rec / "truth.parquet", load=load_path)
    html = out / "report.html"
    report = build_report(run, html, bootstrap=bootstrap, seed=seed,
                          title=f"aekit demo — cdm '{DEMO_DEFAULTS['preset']}' preset, "
                          f"N0 = {params.N0}, seed {seed}")
    step("fit+report", t0, f"report -> {html}")
    say("[5/5] done")
    timings["total"] = time.perf_counter() - t_all
    size = dir_size(out)
    if size > MAX_BYTES:
        say(f"  warning: the demo wrote {size / 2**20:.0f} MB (budget {MAX_BYTES / 2**20:.0f} MB)")
    return {
        "report": html,
        "json": Path(report["json"]),
        "headline": headline(report),
        "timings_s": timings,
        "bytes": size,
    }


def _params_dict(params: Any) -> dict[str, Any]:
    if hasattr(params, "to_dict"):
        return dict(params.to_dict())
    from dataclasses import asdict, is_dataclass

    return asdict(params) if is_dataclass(params) else {"repr": repr(params)}
