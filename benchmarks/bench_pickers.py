"""Onset pickers: accuracy per SNR and speed, aekit against ObsPy and vallenae on the same records.

Set-up (spec): 150 kHz decaying burst, tau 100 us, fs 10 MHz, 4096-sample records, white noise,
SNR = 20 log10(peak / noise rms) in {40, 20, 10, 6, 3} dB, fractional onsets uniform in
[1792, 2304). Errors are |pick - true onset| in samples; a miss (NaN, or no pick) counts as an
infinite error in p90_with_misses, the number the chart shows.

Timing: seconds per 1e6 samples on the 20 dB records, best of several interleaved rounds in one
run (ratios side by side on a loaded 2-core machine, not absolute speeds).

Run: ``python -m benchmarks.bench_pickers [--quick]`` -> docs/bench_pickers.json, .png
"""

from __future__ import annotations

import argparse
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

from aekit.pickers import DEFAULT_PICKER, PICKERS, pick, synthetic_burst
from aekit.tables import versions, write_json

FS = 10e6
N = 4096
SNRS = (40, 20, 10, 6, 3)
DOCS = Path(__file__).resolve().parent.parent / "docs"
TARGETS = {20: (1.5, 3.0), 10: (4.0, 8.0), 6: (5.0, 12.0), 3: (None, 60.0)}


def _per_record(fn: Callable[[np.ndarray], float]) -> Callable[[np.ndarray], np.ndarray]:
    def run(x: np.ndarray) -> np.ndarray:
        return np.array([fn(np.ascontiguousarray(r)) for r in x], dtype=np.float64)

    return run


def anchors() -> dict[str, Callable[[np.ndarray], np.ndarray]]:
    """ObsPy and vallenae pickers as used out of the box (integer onsets; argmin/argmax)."""
    import vallenae.timepicker as vt
    from obspy.signal import trigger as tr

    nsta, nlta = 50, 250  # 5 us / 25 us, as aekit's STA/LTA defaults

    def first_on(cf: np.ndarray, on: float, start: int) -> float:
        above = np.nonzero(cf[start:] >= on)[0]
        return float(above[0] + start) if above.size else np.nan

    def baer(r: np.ndarray) -> float:
        p, _ = tr.pk_baer(r.astype(np.float32), int(FS), 20, 60, 7.0, 12.0, 100, 100)
        return float(p) if p > 0 else np.nan

    out = {
        "obspy.recursive_sta_lta": lambda r: first_on(tr.recursive_sta_lta(r, nsta, nlta), 2.0,
                                                      3 * nlta),
        "obspy.classic_sta_lta": lambda r: first_on(tr.classic_sta_lta(r, nsta, 500), 3.0, 500),
        "obspy.aic_simple": lambda r: float(np.argmin(tr.aic_simple(r))),
        "obspy.pk_baer": baer,
        "obspy.energy_ratio": lambda r: float(np.argmax(tr.energy_ratio(r, 100))),
        "obspy.modified_energy_ratio": lambda r: float(
            np.argmax(tr.modified_energy_ratio(r, 100))),
        "vallenae.aic": lambda r: float(vt.aic(r)[1]),
        "vallenae.hinkley": lambda r: float(vt.hinkley(r)[1]),
        "vallenae.energy_ratio": lambda r: float(vt.energy_ratio(r)[1]),
        "vallenae.modified_energy_ratio": lambda r: float(vt.modified_energy_ratio(r)[1]),
    }
    return {k: _per_record(v) for k, v in out.items()}


def methods() -> dict[str, tuple[str, Callable[[np.ndarray], np.ndarray]]]:
    out: dict[str, tuple[str, Callable[[np.ndarray], np.ndarray]]] = {
        f"aekit.{name}": ("aekit", (lambda x, name=name: pick(x, FS, name).onset))
        for name in PICKERS
    }
    out.update({k: ("anchor", v) for k, v in anchors().items()})
    return out


def stats(err: np.ndarray) -> dict[str, float]:
    miss = np.isnan(err)
    e = np.abs(err[~miss])
    with_miss = np.where(miss, np.inf, np.abs(err))
    return {
        "median": float(np.median(e)) if e.size else None,
        "p90": float(np.percentile(e, 90)) if e.size else None,
        "missed": float(miss.mean()),
        "p90_with_misses": float(np.percentile(with_miss, 90, method="higher")),
    }


def pareto(points: list[tuple[float, float, str]]) -> list[str]:
    """Names on the Pareto front (no other point is both faster and more accurate)."""
    front = []
    for t, e, name in points:
        if not np.isfinite(e):
            continue
        if not any((t2 <= t and e2 <= e) and (t2 < t or e2 < e) for t2, e2, _ in points):
            front.append(name)
    return front


def run(quick: bool) -> dict:
    m = 150 if quick else 1000
    rounds = 3 if quick else 7
    rng = np.random.default_rng(2005)
    data = {}
    for snr in SNRS:
        on = rng.uniform(1792, 2304, m)
        data[snr] = (on, synthetic_burst(N, FS, on, snr, rng))
    meths = methods()
    pick(data[20][1][:4], FS)  # the two-step calibration (cached, ~0.3 s) is not timed
    results: dict[str, dict] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name, (kind, fn) in meths.items():
            per = {}
            for snr, (on, x) in data.items():
                with np.errstate(all="ignore"):
                    per[str(snr)] = stats(fn(x) - on)
            results[name] = {"kind": kind, "snr": per}
        # timing: interleaved rounds over all methods, best round per method
        x = data[20][1]
        best = dict.fromkeys(meths, np.inf)
        for _ in range(rounds):
            for name, (_, fn) in meths.items():
                t0 = time.perf_counter()
                with np.errstate(all="ignore"):
                    fn(x)
                best[name] = min(best[name], time.perf_counter() - t0)
    for name in meths:
        results[name]["ms_per_1e6_samples"] = 1e3 * best[name] / x.size * 1e6
    default = f"aekit.{DEFAULT_PICKER}"
    ratio = results["obspy.aic_simple"]["ms_per_1e6_samples"] / results[default][
        "ms_per_1e6_samples"]
    checks = {}
    for snr in SNRS:
        s = results[default]["snr"][str(snr)]
        ok = None  # no spec target at 40 dB: only the comparison with the anchors
        if snr in TARGETS:
            bmed, bp90 = TARGETS[snr]
            ok = s["p90"] is not None and s["p90"] <= bp90
            if bmed is not None:
                ok = ok and s["median"] <= bmed and s["missed"] == 0.0
            else:
                ok = ok and s["missed"] <= 0.10
        best_anchor = min(
            (r["snr"][str(snr)]["p90_with_misses"] for r in results.values()
             if r["kind"] == "anchor"), default=np.inf)
        checks[str(snr)] = {"target_met": ok if ok is None else bool(ok),
                            "p90_with_misses": s["p90_with_misses"],
                            "best_anchor_p90_with_misses": best_anchor,
                            "at_or_better_than_best_anchor": bool(
                                s["p90_with_misses"] <= best_anchor)}
    fronts = {
        str(snr): pareto([(r["ms_per_1e6_samples"], r["snr"][str(snr)]["p90_with_misses"], k)
                          for k, r in results.items()])
        for snr in SNRS
    }
    # the default picker at other sampling rates (records of 1024-4096 samples, onset mid-record)
    rates = {}
    for fs, n in ((1e6, 1024), (2e6, 2048), (5e6, 4096), (10e6, 4096)):
        row = {}
        for snr in SNRS:
            on = rng.uniform(n / 2 - 100, n / 2 + 100, m // 2)
            with np.errstate(all="ignore"):
                row[str(snr)] = stats(pick(synthetic_burst(n, fs, on, snr, rng), fs).onset - on)
        rates[f"{fs:g}"] = {"samples": n, "snr": row}
    # another burst shape (20 us rise): reference calibration against the shape's own
    shapes = {}
    for label, opts in (("reference calibration", {}),
                        ("calibrated for the rise", {"burst": {"rise": 20e-6}}),
                        ("constant correction", {"correction": "constant"})):
        row = {}
        for snr in SNRS:
            on = rng.uniform(1792, 2304, m // 2)
            x = synthetic_burst(N, FS, on, snr, rng, rise=20e-6)
            with np.errstate(all="ignore"):
                row[str(snr)] = stats(pick(x, FS, **opts).onset - on)
        shapes[label] = row
    return {
        "default_at_other_rates": rates,
        "default_on_burst_with_20us_rise": shapes,
        "setup": {"fs_hz": FS, "samples": N, "records_per_snr": m, "snr_db": list(SNRS),
                  "burst": "150 kHz, tau 100 us, abrupt onset (aekit.pickers.synthetic_burst)",
                  "onsets": "uniform [1792, 2304) samples", "seed": 2005,
                  "timing": "best of interleaved rounds on the 20 dB records, one run; ratios "
                            "side by side on a shared 2-core machine",
                  "quick": quick, "versions": versions()},
        "default_picker": DEFAULT_PICKER,
        "speedup_default_vs_obspy_aic_simple": ratio,
        "targets": checks,
        "pareto_front": fronts,
        "methods": results,
    }


def chart(res: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    snrs = res["setup"]["snr_db"]
    fig, axes = plt.subplots(1, len(snrs), figsize=(4.2 * len(snrs), 4.6), sharex=True,
                             sharey=True)
    ceiling = 3000.0
    for ax, snr in zip(axes, snrs, strict=True):
        pts = []
        for name, r in res["methods"].items():
            t = r["ms_per_1e6_samples"]
            e = r["snr"][str(snr)]["p90_with_misses"]
            shown = min(e, ceiling) if np.isfinite(e) else ceiling
            shown = max(shown, 0.05)
            aek = r["kind"] == "aekit"
            star = name == f"aekit.{res['default_picker']}"
            ax.scatter(t, shown, marker="*" if star else ("o" if aek else "s"),
                       s=160 if star else (46 if aek else 36),
                       facecolor="C0" if aek else "none", edgecolor="C0" if aek else "C3",
                       zorder=3)
            ax.annotate(name.split(".", 1)[1][:14], (t, shown), fontsize=6, xytext=(3, 2),
                        textcoords="offset points", color="C0" if aek else "C3")
            pts.append((t, shown, name))
        front = sorted((t, e) for t, e, n in pts if n in res["pareto_front"][str(snr)])
        if front:
            ft, fe = zip(*front, strict=True)
            ax.step(ft, fe, where="post", color="k", lw=1.0, alpha=0.6, zorder=2,
                    label="Pareto front")
        ax.axhline(ceiling, color="grey", lw=0.6, ls=":")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(f"SNR {snr} dB")
        ax.set_xlabel("time per 1e6 samples (ms)")
        ax.grid(True, which="both", alpha=0.2)
    axes[0].set_ylabel("p90 |onset error| (samples; misses = infinite,\nshown at the dotted "
                       "ceiling)")
    axes[0].scatter([], [], marker="o", facecolor="C0", edgecolor="C0", label="aekit")
    axes[0].scatter([], [], marker="*", s=120, facecolor="C0", edgecolor="C0",
                    label=f"aekit default ({res['default_picker']})")
    axes[0].scatter([], [], marker="s", facecolor="none", edgecolor="C3",
                    label="anchors (ObsPy, vallenae)")
    axes[0].legend(fontsize=7, loc="lower left")
    fig.suptitle(
        f"Onset pickers, 150 kHz burst at 10 MHz, {res['setup']['records_per_snr']} records "
        f"per SNR (timings: ratios in one run)", fontsize=10)
    fig.tight_layout()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from aekit.tables import atomic_path

        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="150 records per SNR (< 60 s)")
    args = ap.parse_args(argv)
    res = run(args.quick)
    write_json(res, DOCS / "bench_pickers.json")
    chart(res, DOCS / "bench_pickers.png")
    print(f"{'method':34s} {'ms/1e6':>8s} " + " ".join(f"{s:>17d}dB" for s in SNRS))
    for name, r in res["methods"].items():
        cells = []
        for s in SNRS:
            st = r["snr"][str(s)]
            cells.append("      all missed  " if st["median"] is None else
                         f"{st['median']:6.2f}/{st['p90']:7.2f} {100 * st['missed']:3.0f}%")
        print(f"{name:34s} {r['ms_per_1e6_samples']:8.1f} " + " ".join(cells))
    for title, block in (("default picker at other rates", {
            k: v["snr"] for k, v in res["default_at_other_rates"].items()}),
            ("default picker, burst with 20 us rise", res["default_on_burst_with_20us_rise"])):
        print(title)
        for name, row in block.items():
            print(f"  {name:32s} " + " ".join(
                "      all missed  " if row[str(s)]["median"] is None else
                f"{row[str(s)]['median']:6.2f}/{row[str(s)]['p90']:7.2f} "
                f"{100 * row[str(s)]['missed']:3.0f}%" for s in SNRS))

    def verdict(v: dict) -> str:
        t = "-" if v["target_met"] is None else ("ok" if v["target_met"] else "MISSED")
        return t + ("" if v["at_or_better_than_best_anchor"] else " (worse than an anchor)")

    print(f"default {res['default_picker']}: {res['speedup_default_vs_obspy_aic_simple']:.2f}x "
          "faster than obspy aic_simple; targets: "
          + ", ".join(f"{k} dB {verdict(v)}" for k, v in res["targets"].items()))


if __name__ == "__main__":
    main()
