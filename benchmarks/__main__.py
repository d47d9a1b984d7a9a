"""Run every benchmark and regenerate docs/performance.md.

    python -m benchmarks all [--quick]     # every benchmarks/bench_*.py, then the stability map
    python -m benchmarks NAME ... [--quick]  # some of them (e.g. pickers cdm stability)
    python -m benchmarks report            # only regenerate docs/performance.md from docs/*.json

Each benchmark runs in its own subprocess (``python -m benchmarks.bench_NAME [--quick]``), one
after the other, so that a failing or memory-hungry one cannot take the others down and the
timings of one are not disturbed by another. Full mode is sized to about ten minutes on the
2-core development machine; ``--quick`` to a few minutes (each module < 60 s). The run's
statuses and wall times go to docs/bench_all.json; docs/performance.md is then rebuilt from the
JSON files every benchmark wrote (tables of their headline numbers, links to their charts, the
machine they ran on).

``--quick`` is a check (CI): the published full-mode results in docs/ are put back after each
module and the quick outputs land in $TMPDIR/aekit-bench-quick/ with their statuses in its
bench_all.json; ``--quick --publish`` leaves them in docs/ and rebuilds the page.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
BENCH = Path(__file__).resolve().parent
#: words that mark a headline number in a benchmark's JSON (ratios measured in one run)
QUICK_DIR = Path(tempfile.gettempdir()) / "aekit-bench-quick"
HEADLINE_WORDS = frozenset({"ratio", "speedup", "over", "vs", "faster"})


def available() -> list[str]:
    """Benchmark names: bench_<name>.py modules, then "stability"."""
    names = sorted(p.stem[len("bench_"):] for p in BENCH.glob("bench_*.py"))
    return [*names, "stability"]


def module_of(name: str) -> str:
    return "benchmarks.stability" if name == "stability" else f"benchmarks.bench_{name}"


def outputs_of(name: str) -> list[Path]:
    """The docs/ files a benchmark writes."""
    if name == "stability":
        return [DOCS / "stability.json", *sorted(DOCS.glob("stability_*.png"))]
    return [DOCS / f"bench_{name}.json", DOCS / f"bench_{name}.png"]


def run_one(name: str, quick: bool, timeout_s: float, keep: Path | None = None
            ) -> dict[str, Any]:
    """Run one benchmark in a subprocess.

    With ``keep`` (quick mode), the published docs/ results are put back afterwards and the
    quick outputs moved to ``keep``: a CI check must not overwrite full-mode results.
    """
    cmd = [sys.executable, "-m", module_of(name), *(["--quick"] if quick else [])]
    saved = {p: p.read_bytes() for p in outputs_of(name) if p.exists()} if keep else {}
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout_s)
        code, tail = proc.returncode, (proc.stderr or proc.stdout).strip().splitlines()[-3:]
    except subprocess.TimeoutExpired:
        code, tail = -1, [f"timed out after {timeout_s:.0f} s"]
    wall = time.perf_counter() - t0
    if keep is not None:
        keep.mkdir(parents=True, exist_ok=True)
        for p in outputs_of(name):
            if p.exists():
                shutil.move(str(p), str(keep / p.name))
        for p, data in saved.items():
            p.write_bytes(data)
    status = "ok" if code == 0 else "failed"
    print(f"  {name:12s} {status:6s} {wall:7.1f} s   {' '.join(cmd[2:])}", flush=True)
    if code != 0:
        for line in tail:
            print(f"      {line}", flush=True)
    return {"name": name, "command": "python " + " ".join(cmd[1:]), "status": status,
            "returncode": code, "wall_s": wall, "tail": tail if code else []}


# ----------------------------------------------------------------------------- report
def machine() -> dict[str, Any]:
    import numpy

    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    from aekit.tables import versions

    return {"nproc": os.cpu_count(), "cpu": cpu, "python": platform.python_version(),
            "numpy": numpy.__version__, "platform": platform.platform(),
            "versions": versions(),
            "date_utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}


def headline(obj: Any, path: str = "", out: list | None = None, limit: int = 14) -> list:
    """(path, value) of numeric leaves whose key looks like a ratio/speedup, depth-first."""
    out = [] if out is None else out
    if len(out) >= limit:
        return out
    if isinstance(obj, dict):
        for k, v in obj.items():
            headline(v, f"{path}.{k}" if path else str(k), out, limit)
    elif isinstance(obj, list):
        for i, v in enumerate(obj[:40]):
            headline(v, f"{path}[{i}]", out, limit)
    elif isinstance(obj, (int, float)) and not isinstance(obj, bool):
        key = path.rsplit(".", 1)[-1].lower()
        tokens = set(key.replace("[", "_").replace("-", "_").replace("/", "_").split("_"))
        if tokens & HEADLINE_WORDS and len(out) < limit:
            out.append((path, float(obj)))
    return out


#: curated headline ratios: (benchmark, JSON path, what it means); missing ones are skipped
HEADLINES = (
    ("cdm", "ratio_1e-5[0].ratio_engine",
     "records sampler vs strain stepping at the unbiased d_eps = 1e-5, paper N0 = 784, x faster"),
    ("cdm", "ratio_1e-5[-1].ratio_engine",
     "the same at the largest N0 (1e5 in full mode; the ratio falls with N0, see docs/cdm.md)"),
    ("pickers", "speedup_default_vs_obspy_aic_simple",
     "default picker vs a per-record loop of ObsPy aic_simple, x faster"),
    ("fit", "xmin_scan[1].speedup", "xmin scan vs powerlaw 2.0 at n = 1e4, x faster"),
    ("fit", "xmin_scan[3].speedup", "the same at n = 1e5"),
    ("fit", "fixed_range[0].aekit_rmse_over_crb",
     "RMSE / Cramer-Rao bound, untruncated fit (1 = efficient)"),
    ("read", "files.tradb_flac.ratio_aekit_vs_obspy",
     "checked aekit.read vs obspy.read on a FLAC .tradb (> 1: aekit faster)"),
    ("read", "files.mseed.ratio_aekit_vs_obspy", "the same on MiniSEED"),
    ("process", "triggered_tradb.ratio_chain_over_obspy_read",
     "whole chain (read, pick, features, events) vs obspy.read alone, .tradb, x"),
    ("process", "continuous_mseed.ratio_chain_over_obspy_read",
     "the same on continuous MiniSEED, x"),
    ("batch", "process_w1_over_read", "aekit process (1 worker, with part files) vs reading, x"),
    ("batch", "speedup_2_workers", "2 dask workers vs 1 (2 shared cores)"),
    ("synth", "speed.ratio_vallenae_to_aekit_write_wall",
     "aekit .tradb writer vs vallenae's, x faster"),
)


def lookup(obj: Any, path: str) -> Any:
    """Value at ``a.b[0].c`` (negative indices allowed) or None."""
    import re

    for part in re.findall(r"[^.\[\]]+|\[-?\d+\]", path):
        try:
            obj = obj[int(part[1:-1])] if part.startswith("[") else obj[part]
        except (KeyError, IndexError, TypeError, ValueError):
            return None
    return obj


def _fmt(v: float) -> str:
    return f"{v:.3g}" if abs(v) < 1e4 else f"{v:.3e}"


def _stability_section(st: dict[str, Any]) -> list[str]:
    s = st.get("summary", {})
    lines = ["## Stability map (where each method fails, and whether it says so)", "",
             f"Regenerate: `{st.get('command', 'python -m benchmarks.stability')}` "
             "(docs/stability.json). Outcomes per trial: **ok** (within tolerance), "
             "**reported** (NaN / low quality / FitError / FitWarning / NumericalError), "
             "**silent** (a confident wrong number — what must not happen).", ""]
    if "pickers" in s:
        rises = ", ".join(f"{1e6 * r:g}" for r in st["pickers"]["rise_s"][1:])
        lines += ["| picker | lowest SNR with >= 50 % ok (abrupt burst) | worst silent rate, "
                  f"abrupt burst | worst silent rate, rise {rises} us |", "|---|---|---|---|"]
        for name, v in s["pickers"].items():
            low = v["lowest_snr_ok_abrupt"]
            lines.append(f"| {name} | {'none' if low is None else f'{low:g} dB'} | "
                         f"{100 * v['max_silent_abrupt']:.0f} % | "
                         f"{100 * v['max_silent_slow_rise']:.0f} % |")
        lines += ["", "![pickers](stability_pickers.png)", ""]
    if "fit" in s:
        lines += ["| fit model, data range | worst silent rate over n and alpha |", "|---|---|"]
        for key, v in s["fit"].items():
            model, d = key.split("|")
            lines.append(f"| {model}, {d} decade(s) | {100 * v['max_silent']:.0f} % |")
        lines += ["", "![fit](stability_fit.png)", ""]
    if "analytic" in s:
        a = s["analytic"]
        lines += [f"Analytic law: {a['silent_cells']} silent cell(s), {a['reported_cells']} "
                  f"reported; largest relative error {a['max_rel_err']:.2g} (near the K = inf "
                  "pole, within the float64 rounding of the strain itself).", "",
                  "![analytic](stability_analytic.png)", ""]
    if "simulator" in s:
        m = s["simulator"]
        lines += [f"Simulator: {m['silent_cells']} silent cell(s); largest |z| of events per "
                  f"line against H_K: {m['max_abs_z']:.2f} (restructurings sum to K exactly).",
                  "", "![simulator](stability_simulator.png)", ""]
    return lines


def write_report(runs: list[dict[str, Any]] | None = None, quick: bool | None = None) -> Path:
    """Rebuild docs/performance.md from docs/bench_*.json, docs/stability.json, bench_all.json."""
    from aekit.tables import atomic_path, write_json

    all_path = DOCS / "bench_all.json"
    if runs is not None:
        mach = machine()
        runs = [{**r, "date_utc": r.get("date_utc", mach.get("date_utc"))} for r in runs]
        old = json.loads(all_path.read_text()) if all_path.exists() else {}
        if old.get("quick") == quick and len(runs) < len(available()):
            # a subset rerun updates its rows and keeps the others (with their own dates)
            prev = {r["name"]: {"date_utc": (old.get("machine") or {}).get("date_utc"), **r}
                    for r in old.get("runs", [])}
            prev.update({r["name"]: r for r in runs})
            runs = [prev[n] for n in available() if n in prev]
        write_json({"quick": quick, "machine": mach, "runs": runs}, all_path)
    summary = json.loads(all_path.read_text()) if all_path.exists() else {"runs": []}
    mach = summary.get("machine") or machine()
    mode = "--quick" if summary.get("quick") else "full"
    lines = [
        "# Performance: speed and accuracy, side by side with the anchors", "",
        "Regenerate everything: `python -m benchmarks all` (about ten minutes here; "
        "`python -m benchmarks all --quick` in a few); this page alone: "
        "`python -m benchmarks report`.", "",
        "All timings are ratios measured side by side in one run on a shared, loaded machine; "
        "absolute seconds are indicative only.", "",
        "## Machine", "",
        f"- CPUs (`nproc`): {mach.get('nproc')}; CPU model: {mach.get('cpu')}",
        f"- Python {mach.get('python')}, numpy {mach.get('numpy')}; "
        + ", ".join(f"{k} {v}" for k, v in (mach.get("versions") or {}).items()
                    if k not in ("numpy",)),
        f"- last run: {mach.get('date_utc')} ({mode} mode)", "",
    ]
    if summary.get("runs"):
        lines += ["## Last run", "",
                  "| benchmark | status | wall time (s) | date (UTC) | command |",
                  "|---|---|---|---|---|"]
        for r in summary["runs"]:
            lines.append(f"| {r['name']} | {r['status']} | {r['wall_s']:.1f} | "
                         f"{r.get('date_utc', '')} | `{r['command']}` |")
        lines.append("")
    rows = []
    for name, path, what in HEADLINES:
        js = DOCS / f"bench_{name}.json"
        v = lookup(json.loads(js.read_text()), path) if js.exists() else None
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            rows.append(f"| {name} | {what} | {_fmt(float(v))} | `{path}` |")
    if rows:
        lines += ["## Headline ratios", "", "Measured side by side in one run; regenerate "
                  "with `python -m benchmarks NAME` (full mode).", "",
                  "| benchmark | ratio | value | JSON path |", "|---|---|---|---|", *rows, ""]
    lines += ["## Headline numbers per benchmark", "",
              "Ratios (and speedups) read from each benchmark's JSON; its own page in docs/ "
              "explains the set-up. Charts: log scales where spans are wide, aekit and the "
              "anchors (ObsPy, vallenae, powerlaw) marked apart.", ""]
    for name in available():
        if name == "stability":
            continue
        js = DOCS / f"bench_{name}.json"
        if not js.exists():
            lines += [f"### {name}", "", f"not run yet: `python -m benchmarks.bench_{name}`", ""]
            continue
        data = json.loads(js.read_text())
        lines += [f"### {name}", "",
                  f"Regenerate: `python -m benchmarks.bench_{name}` (`--quick` for CI); "
                  f"data docs/bench_{name}.json; details docs/{name}.md when present.", ""]
        rows = headline(data)
        if rows:
            lines += ["| quantity | value |", "|---|---|"]
            lines += [f"| `{p}` | {_fmt(v)} |" for p, v in rows]
            lines.append("")
        if (DOCS / f"bench_{name}.png").exists():
            lines += [f"![{name}](bench_{name}.png)", ""]
    st = DOCS / "stability.json"
    if st.exists():
        lines += _stability_section(json.loads(st.read_text()))
    out = DOCS / "performance.md"
    with atomic_path(out) as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="+", help="'all', 'report', or benchmark names "
                    f"({', '.join(available())})")
    ap.add_argument("--quick", action="store_true", help="CI sizes (each module < 60 s)")
    ap.add_argument("--publish", action="store_true",
                    help="with --quick: leave the quick results in docs/ (default: keep the "
                    "published full-mode results there; quick ones go to "
                    "$TMPDIR/aekit-bench-quick)")
    ap.add_argument("--timeout", type=float, default=None,
                    help="per-benchmark limit in s (default 300 quick, 1200 full)")
    args = ap.parse_args(argv)
    names = available() if "all" in args.names else [n for n in args.names if n != "report"]
    unknown = sorted(set(names) - set(available()))
    if unknown:
        ap.error(f"unknown benchmark(s) {', '.join(unknown)}; have {', '.join(available())}")
    runs = None
    if names:
        timeout = args.timeout or (300.0 if args.quick else 1200.0)
        print(f"benchmarks ({'quick' if args.quick else 'full'}): {', '.join(names)}")
        t0 = time.perf_counter()
        # outside the repository: nothing for a "git add docs/" to pick up by mistake
        keep = QUICK_DIR if args.quick and not args.publish else None
        runs = [run_one(n, args.quick, timeout, keep) for n in names]
        print(f"  total {time.perf_counter() - t0:.1f} s"
              + (f"; quick outputs in {keep}" if keep else ""))
        if keep is not None:  # the published tables stay; record the check only
            from aekit.tables import write_json

            write_json({"quick": True, "machine": machine(), "runs": runs},
                       keep / "bench_all.json")
            print(f"-> {keep / 'bench_all.json'} (docs/performance.md unchanged)")
            return 0 if all(r["status"] == "ok" for r in runs) else 1
    path = write_report(runs, args.quick if runs is not None else None)
    print(f"-> {path}")
    return 0 if runs is None or all(r["status"] == "ok" for r in runs) else 1


if __name__ == "__main__":
    sys.exit(main())
