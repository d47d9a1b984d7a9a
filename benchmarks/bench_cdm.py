"""Speed and accuracy of the cdm engines and of the eq. (1) integrator, side by side.

Run ``python -m benchmarks.bench_cdm [--quick]``; writes ``docs/bench_cdm.json`` and
``docs/bench_cdm.png``. All timings are wall-clock seconds measured in one run on one core
(the machine may be shared: compare the ratios, which are measured side by side).

1. Records sampler throughput (events/s) for the paper preset with K = 1000, N0 up to 1e6:
   the sampler alone (engine + time ordering: a time-sorted catalog of arrays) and the full
   ``cdm.simulate`` DataFrame (positions, heights, force jumps).
2. Time versus error of records, matrix and stepped (several d_eps): error = bias of the mean
   avalanche size against the exact analytic mean (spec: +5 % at 1e-3, +0.8 % at 1e-4).
3. Speed ratio records / stepped at d_eps = 1e-5 (unbiased), same N0 and eps_max.
4. Eq. (1) on a 1e4-point grid: integration step versus max relative error against adaptive
   quadrature (scipy.integrate.quad, epsrel 1e-12) and versus time.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

import cdm
from cdm.engines import make_births, run_matrix, run_records, run_stepped
from cdm.simulate import time_order

DOCS = Path(__file__).resolve().parent.parent / "docs"


def _best(fn, repeat: int, cpu: bool = False):
    """Best wall time of ``repeat`` calls (and best process CPU time when ``cpu``).

    The previous result is dropped before each call, so a call reuses the memory of the
    last one (steady state) instead of holding two catalogs at once.
    """
    best, best_cpu, out = math.inf, math.inf, None
    for _ in range(repeat):
        out = None
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    return (best, best_cpu, out) if cpu else (best, out)


def bench_throughput(n0s: list[int], repeat: int) -> list[dict]:
    rows = []
    for n0 in n0s:
        p = cdm.Params.preset("paper", N0=n0, K=1000)
        b = make_births(p)

        def sampler(p=p, b=b):
            ev = run_records(p, b, 0.1, np.random.default_rng(1))
            _order, eps = time_order(ev["eps"], return_sorted=True)
            return eps.size

        t_s, c_s, n = _best(sampler, repeat if n0 >= 1_000_000 else 2 * repeat, cpu=True)
        t_f, c_f, df = _best(lambda p=p: cdm.simulate(p, 0.1, seed=1),
                             repeat if n0 >= 1_000_000 else 2 * repeat, cpu=True)
        rows.append({"N0": n0, "K": 1000, "events": int(n), "sampler_s": t_s,
                     "sampler_cpu_s": c_s, "sampler_events_per_s": n / t_s,
                     "sampler_events_per_cpu_s": n / c_s, "simulate_s": t_f,
                     "simulate_cpu_s": c_f, "simulate_events_per_s": len(df) / t_f,
                     "simulate_events_per_cpu_s": len(df) / c_f})
        print(f"records N0={n0:>8}: {n} events, sampler {n / t_s / 1e6:.2f} M/s wall "
              f"({n / c_s / 1e6:.2f} M/s CPU), simulate {len(df) / t_f / 1e6:.2f} M/s wall "
              f"({len(df) / c_f / 1e6:.2f} M/s CPU)")
    return rows


_FRESH = r"""
import json, sys, time
import numpy as np
import cdm

def touch_ms_per_mb(mb):
    t = time.perf_counter()
    a = np.empty(mb * 2**17)
    a.fill(1.0)
    return (time.perf_counter() - t) * 1e3 / mb, a

cdm.simulate(cdm.Params.preset("paper", N0=1000, K=1000), 0.1, seed=1)  # imports, caches
n0 = int(sys.argv[1])
p = cdm.Params.preset("paper", N0=n0, K=1000)
fresh, hold = touch_ms_per_mb(128)  # memory this process never touched (held: not reused)
t0, c0 = time.perf_counter(), time.process_time()
df = cdm.simulate(p, 0.1, seed=1)
first, first_cpu = time.perf_counter() - t0, time.process_time() - c0
nbytes, events = int(df.memory_usage(index=False).sum()), len(df)
del df
reused, keep = touch_ms_per_mb(128)  # pages of the catalog, just freed
del keep
t0 = time.perf_counter()
cdm.simulate(p, 0.1, seed=1)  # the same call again in this process
second = time.perf_counter() - t0
print(json.dumps({"first_s": first, "first_cpu_s": first_cpu, "catalog_bytes": nbytes,
                  "events": events, "events_per_s": events / first, "second_s": second,
                  "second_events_per_s": events / second,
                  "fresh_touch_ms_per_mb": fresh, "reused_touch_ms_per_mb": reused}))
"""


#: glibc told to keep freed memory in the process (no trim, no mmap for big blocks)
KEEP_MEMORY = {"MALLOC_TRIM_THRESHOLD_": str(2**36), "MALLOC_MMAP_THRESHOLD_": str(2**32)}


def bench_first_call(n0: int, keep_memory: bool = False) -> dict:
    """cdm.simulate called twice in a fresh process (imports warmed on a tiny run).

    On this VM memory a process has never touched costs up to ~10x more to fault in than
    memory it reuses; a big catalog's first call pays that for all of its columns. The same
    process measures both touch costs, and a second call shows what is left once the memory
    is there (with ``keep_memory`` glibc keeps the freed catalog for it instead of returning
    it to the system).
    """
    import json
    import os
    import subprocess
    import sys

    env = {**os.environ, **(KEEP_MEMORY if keep_memory else {})}
    out = subprocess.run([sys.executable, "-c", _FRESH, str(n0)], capture_output=True,
                         text=True, check=True, env=env)
    r = json.loads(out.stdout.strip().splitlines()[-1])
    r["N0"] = n0
    r["keep_memory"] = keep_memory
    print(f"fresh process{' (malloc keeps memory)' if keep_memory else ''}, N0={n0}: first "
          f"call {r['first_s']:.2f} s, second {r['second_s']:.2f} s; catalog "
          f"{r['catalog_bytes'] / 2**20:.0f} MB; first touch {r['fresh_touch_ms_per_mb']:.2f} "
          f"ms/MB vs reused {r['reused_touch_ms_per_mb']:.2f} ms/MB")
    return r


def _exact_mean_size(p: cdm.Params, eps_max: float) -> float:
    s = np.arange(1, int(p.K) + 1)
    D = cdm.size_distribution(p, s, eps_max)
    return float((s * D).sum() / D.sum())


def bench_engines(n0: int, d_epss: list[float], eps_max: float = 0.1) -> list[dict]:
    p = cdm.Params.preset("paper", N0=n0)
    exact = _exact_mean_size(p, eps_max)
    b = make_births(p)
    rows = []
    runs = [("records", None), ("matrix", None)] + [("stepped", d) for d in d_epss]
    for method, d in runs:
        rng = np.random.default_rng(5)
        t0 = time.perf_counter()
        if method == "records":
            ev = run_records(p, b, eps_max, rng)
        elif method == "matrix":
            ev = run_matrix(p, b, eps_max, rng)
        else:
            ev = run_stepped(p, b, eps_max, rng, d)
        dt = time.perf_counter() - t0
        s = ev["s"]
        bias = s.mean() / exact - 1
        se = s.std() / math.sqrt(s.size) / exact
        rows.append({"method": method, "d_eps": d, "N0": n0, "events": int(s.size),
                     "time_s": dt, "mean_size": float(s.mean()), "exact_mean_size": exact,
                     "bias": float(bias), "bias_se": float(se)})
        lab = method if d is None else f"stepped d_eps={d:g}"
        print(f"{lab:>22}: {dt:8.3f} s, mean size bias {100 * bias:+.2f} % "
              f"(+- {100 * se:.2f} %)")
    return rows


def bench_ratio(n0: int, repeat: int, eps_max: float = 0.1, d_eps: float = 1e-5) -> dict:
    p = cdm.Params.preset("paper", N0=n0)
    b = make_births(p)
    t_rec, _ = _best(lambda: run_records(p, b, eps_max, np.random.default_rng(2)), repeat)
    t_sim, _ = _best(lambda: cdm.simulate(p, eps_max, seed=2), repeat)
    t0 = time.perf_counter()
    run_stepped(p, b, eps_max, np.random.default_rng(2), d_eps)
    t_step = time.perf_counter() - t0
    t0 = time.perf_counter()
    cdm.simulate(p, eps_max, seed=2, method="stepped", d_eps=d_eps)
    t_step_sim = time.perf_counter() - t0
    out = {"N0": n0, "eps_max": eps_max, "d_eps": d_eps, "records_engine_s": t_rec,
           "records_simulate_s": t_sim, "stepped_engine_s": t_step,
           "stepped_simulate_s": t_step_sim, "ratio_engine": t_step / t_rec,
           "ratio_simulate": t_step_sim / t_sim}
    print(f"records vs stepped (d_eps={d_eps:g}, N0={n0}): engine x{t_step / t_rec:.0f}, "
          f"full catalog (simulate vs simulate method='stepped') x{t_step_sim / t_sim:.0f}")
    return out


def _quad_full(p: cdm.Params, e: float) -> float:
    from scipy.integrate import quad

    def f(x: float) -> float:
        return math.exp(-(e - x) / p.beta) / p.beta * float(cdm.sigma(p, x, form="fixed"))

    return quad(f, 0.0, e, limit=1000, epsabs=0.0, epsrel=1e-12)[0]


def bench_integrator(presets: list[tuple[str, cdm.Params]], steps: list[float],
                     repeat: int) -> list[dict]:
    from cdm.analytic import default_grid_step

    eps = np.linspace(0.0, 0.1, 10001)
    idx = np.linspace(40, 10000, 20).astype(int)
    rows = []
    for name, p in presets:
        ref = np.array([_quad_full(p, eps[i]) for i in idx])
        h_def = default_grid_step(p, 0.1)
        for h in [*steps, None]:
            t, s = _best(lambda h=h, p=p: cdm.sigma(p, eps, grid_step=h), repeat)
            err = float(np.max(np.abs(s[idx] / ref - 1)))
            rows.append({"preset": name, "grid_step": h if h is not None else h_def,
                         "default": h is None, "time_s": t, "max_rel_error": err,
                         "points": eps.size})
            lab = "default" if h is None else f"{h:g}"
            print(f"eq.(1) {name:>12} step {lab:>8}: {1e3 * t:7.1f} ms, max rel err {err:.1e}")
    return rows


def plot(res: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 4, figsize=(20, 4.6))
    t = res["throughput"]
    n0 = [r["N0"] for r in t]
    ax[0].loglog(n0, [r["sampler_events_per_cpu_s"] for r in t], "o-", color="C0",
                 label="records sampler + time order, per CPU s")
    ax[0].loglog(n0, [r["sampler_events_per_s"] for r in t], "o:", color="C0", alpha=0.6,
                 label="same, per wall s (shared machine)")
    ax[0].loglog(n0, [r["simulate_events_per_cpu_s"] for r in t], "s--", color="C1",
                 label="cdm.simulate DataFrame, per CPU s")
    fc = res.get("first_call")
    if fc:
        ax[0].loglog(fc["N0"], fc["events_per_s"], "x", color="C3", ms=10,
                     label="cdm.simulate, first call in a fresh process (wall)")
    ax[0].axhline(5e6, color="k", lw=0.8, ls=":", label="target 5e6 events/s")
    ax[0].set_xlabel("N0 (lines), K = 1000")
    ax[0].set_ylabel("throughput (events / s, one core)")
    ax[0].set_title("records sampler throughput", fontsize=10)
    ax[0].legend(fontsize=8)

    e = res["engines"]
    for r in e:
        err = max(abs(r["bias"]), r["bias_se"]) * 100
        if r["method"] == "stepped":
            ax[1].errorbar(r["time_s"], err, yerr=100 * r["bias_se"], fmt="o", color="C3")
            ax[1].annotate(f"stepped {r['d_eps']:g}", (r["time_s"], err), fontsize=8,
                           xytext=(4, 4), textcoords="offset points")
        else:
            ax[1].errorbar(r["time_s"], err, yerr=100 * r["bias_se"], fmt="D",
                           color="C0" if r["method"] == "records" else "C2",
                           label=f"{r['method']} (exact; bar = 1 s.e.)")
    ax[1].set_xscale("log")
    ax[1].set_yscale("log")
    ax[1].set_xlabel("engine time (s)")
    ax[1].set_ylabel("|mean size bias| (%), or its s.e. if larger")
    ax[1].set_title(f"engines side by side, N0 = {e[0]['N0']}, eps_max = 0.1", fontsize=10)
    ax[1].legend(fontsize=8)

    g = res["integrator"]
    for name in dict.fromkeys(r["preset"] for r in g):
        rows = sorted([r for r in g if r["preset"] == name and not r["default"]],
                      key=lambda r: r["grid_step"])
        ax[2].loglog([r["grid_step"] for r in rows], [max(r["max_rel_error"], 1e-16)
                                                      for r in rows], "o-", label=name)
        d = next(r for r in g if r["preset"] == name and r["default"])
        ax[2].loglog(d["grid_step"], max(d["max_rel_error"], 1e-16), "k*", ms=12)
        for r in [*rows, d]:
            ax[2].annotate(f"{1e3 * r['time_s']:.0f} ms", (r["grid_step"],
                           max(r["max_rel_error"], 1e-16)), fontsize=7, xytext=(4, -10),
                           textcoords="offset points", color=ax[2].lines[-2].get_color())
    ax[2].axhline(1e-6, color="k", lw=0.8, ls=":", label="target 1e-6")
    ax[2].set_xlabel("integration step (strain)")
    ax[2].set_ylabel("max relative error vs adaptive quad")
    ax[2].set_title("eq. (1), 1e4 points (star: default step)", fontsize=10)
    ax[2].legend(fontsize=8)
    rr = res["ratio_1e-5"]
    n0 = [x["N0"] for x in rr]
    ax[3].loglog(n0, [x["ratio_engine"] for x in rr], "o-", color="C0",
                 label="records sampler / stepped engine")
    ax[3].loglog(n0, [x["ratio_simulate"] for x in rr], "s--", color="C1",
                 label="cdm.simulate records / stepped (whole catalogs)")
    ax[3].axhline(1000, color="k", lw=0.8, ls=":", label="target 1000x")
    ax[3].set_xlabel("N0 (lines), paper preset, eps_max = 0.1")
    ax[3].set_ylabel("speed-up over stepping at d_eps = 1e-5 (x)")
    ax[3].set_title("records vs unbiased stepping, side by side", fontsize=10)
    ax[3].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def tables_markdown(r: dict) -> str:
    """The tables of docs/cdm.md, from a result dict (printed at the end of every run)."""
    out = ["| N0 | events | sampler events/s (CPU) | sampler events/s (wall) | "
           "simulate events/s (CPU) | simulate events/s (wall) |", "|---|---|---|---|---|---|"]
    for t in r["throughput"]:
        out.append(f"| {t['N0']:,} | {t['events']:,} | {t['sampler_events_per_cpu_s'] / 1e6:.1f} M"
                   f" | {t['sampler_events_per_s'] / 1e6:.1f} M | "
                   f"{t['simulate_events_per_cpu_s'] / 1e6:.1f} M | "
                   f"{t['simulate_events_per_s'] / 1e6:.1f} M |")
    fc = r.get("first_call")
    if fc:
        out += ["", f"First call in a fresh process (N0 = {fc['N0']:,}): {fc['first_s']:.2f} s "
                f"wall = {fc['events_per_s'] / 1e6:.1f} M events/s for a "
                f"{fc['catalog_bytes'] / 2**20:.0f} MB catalog; first touch of memory "
                f"{fc['fresh_touch_ms_per_mb']:.2f} ms/MB, reused "
                f"{fc['reused_touch_ms_per_mb']:.2f} ms/MB; second call in that process "
                f"{fc['second_s']:.2f} s = {fc['second_events_per_s'] / 1e6:.1f} M events/s."]
        km = r.get("first_call_keep_memory")
        if km:
            out += ["", f"The same with glibc keeping freed memory ({', '.join(KEEP_MEMORY)}): "
                    f"first call {km['first_s']:.2f} s, second call {km['second_s']:.2f} s = "
                    f"{km['second_events_per_s'] / 1e6:.1f} M events/s."]
    e = r["engines"]
    out += ["", f"Engines, paper preset, N0 = {e[0]['N0']:,}, eps_max = 0.1, exact mean size "
            f"{e[0]['exact_mean_size']:.4f}:", "",
            "| engine | time (s, wall) | events | mean size bias |", "|---|---|---|---|"]
    for x in e:
        lab = x["method"] if x["d_eps"] is None else f"stepped, d_eps = {x['d_eps']:g}"
        out.append(f"| {lab} | {x['time_s']:.3f} | {x['events']:,} | {100 * x['bias']:+.2f} % "
                   f"± {100 * x['bias_se']:.2f} % |")
    out += ["", "| N0 | records engine (s) | stepped engine, d_eps 1e-5 (s) | ratio engines | "
            "simulate records (s) | simulate stepped (s) | ratio catalogs |",
            "|---|---|---|---|---|---|---|"]
    for x in r["ratio_1e-5"]:
        out.append(f"| {x['N0']:,} | {x['records_engine_s']:.2e} | {x['stepped_engine_s']:.2f} | "
                   f"{x['ratio_engine']:.0f} | {x['records_simulate_s']:.2e} | "
                   f"{x.get('stepped_simulate_s', float('nan')):.2f} | "
                   f"{x['ratio_simulate']:.0f} |")
    out += ["", "| preset | step | time (ms) | max rel error |", "|---|---|---|---|"]
    for x in r["integrator"]:
        lab = f"{x['grid_step']:.2g}" + (" (default)" if x["default"] else "")
        out.append(f"| {x['preset']} | {lab} | {1e3 * x['time_s']:.1f} | "
                   f"{x['max_rel_error']:.1e} |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes, < 60 s")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    quick = args.quick
    # the small-N0 ratios first: after the 1e6-line catalogs the allocator's state makes
    # small calls ~1.4x slower (measured: 1267x instead of 1670-1720x at N0 = 784)
    ratio = [bench_ratio(n, repeat=30 if n < 5000 else 5) for n in
             ([784] if quick else [784, 10_000, 100_000])]
    res = {
        "note": "wall-clock seconds on one core of a shared machine, measured side by side in "
                "one run; compare ratios",
        "quick": quick,
        "throughput": bench_throughput([10_000, 100_000] if quick else
                                       [10_000, 100_000, 1_000_000], repeat=2 if quick else 3),
        "engines": bench_engines(20_000 if quick else 100_000,
                                 [1e-3, 3e-4, 1e-4] if quick else [1e-3, 3e-4, 1e-4, 3e-5]),
        "first_call": bench_first_call(100_000 if quick else 1_000_000),
        "first_call_keep_memory": bench_first_call(100_000 if quick else 1_000_000,
                                                   keep_memory=True),
        "ratio_1e-5": ratio,
        "integrator": bench_integrator(
            [("paper", cdm.Params.preset("paper")),
             ("literal", cdm.Params.preset("literal"))],
            [1e-4, 3e-5, 3e-6] if quick else [1e-4, 3e-5, 3e-6, 1e-6], repeat=3),
    }
    res["elapsed_s"] = time.perf_counter() - t0
    from aekit.tables import write_json

    DOCS.mkdir(exist_ok=True)
    write_json(res, DOCS / "bench_cdm.json")
    plot(res, DOCS / "bench_cdm.png")
    print(tables_markdown(res))
    print(f"wrote {DOCS / 'bench_cdm.json'} and .png in {res['elapsed_s']:.1f} s")
    return res


if __name__ == "__main__":
    main()
