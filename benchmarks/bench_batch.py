"""Benchmark of ``aekit process``: 1 vs 2 workers on synthetic recorder files, per-task overhead.

Run ``python -m benchmarks.bench_batch [--quick]``; writes docs/bench_batch.json and
docs/bench_batch.png. All timings are wall-clock ratios measured side by side in one run on
the same (shared, 2-core) machine; absolute seconds depend on the load of the moment.

Measured:
- anchor: ``obspy.read`` of every file (reading only, one process);
- ``aekit.process`` with the real chain (``aekit.read`` + ``aekit.detect_hits`` per file,
  then events and activity) in-process (workers=1) and on a 2-process LocalCluster
  (workers=2), with and without the cluster start-up; the merged tables are compared byte
  for byte;
- per-task overhead: ``aekit.process`` with a task that does nothing (hashing, part write,
  merge, scheduling per file), against dask's own round trip of an empty task.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from aekit.batch import process
from aekit.batch_exec import dask_client
from aekit.batch_testing import noop_task, simple_post, threshold_hits, write_mseed_files
from aekit.tables import versions

DOCS = Path(__file__).resolve().parent.parent / "docs"


def _chain():
    """The real per-file chain and post step when they have landed, else the stand-ins."""
    from importlib.util import find_spec

    from aekit.batch import detect_file

    if find_spec("aekit.hits") and find_spec("aekit.io.read"):
        task, task_name = detect_file, "aekit.read + aekit.detect_hits"
    else:
        task, task_name = threshold_hits, "stand-in threshold_hits"
    if find_spec("aekit.events") and find_spec("aekit.windows"):
        post, post_name = None, "aekit.build_events + aekit.activity"
    else:
        post, post_name = simple_post, "stand-in simple_post (aekit.windows not landed)"
    return task, task_name, post, post_name


def _timed(fn):
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def _same(a: Path, b: Path) -> bool:
    names = ("hits.parquet", "events.parquet", "activity.csv", "failures.csv")
    return all((a / n).read_bytes() == (b / n).read_bytes() for n in names)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="40 files instead of 200 (< 60 s)")
    ap.add_argument("--files", type=int, default=None)
    ap.add_argument("--replot", action="store_true",
                    help="redraw docs/bench_batch.png from docs/bench_batch.json, no runs")
    ap.add_argument("--repeats", type=int, default=None,
                    help="alternating 1- and 2-worker runs, best of each (default 2; quick 1)")
    args = ap.parse_args(argv)
    if args.replot:
        result = json.loads((DOCS / "bench_batch.json").read_text())
        _plot(result, DOCS / "bench_batch.png")
        return result
    n_files = args.files or (40 if args.quick else 200)
    n_noop = 100 if args.quick else 400
    if args.repeats is None:
        args.repeats = 1 if args.quick else 2
    import distributed
    from obspy import read

    task, task_name, post, post_name = _chain()
    load0 = os.getloadavg()[0]
    work = Path(tempfile.mkdtemp(prefix="aekit-bench-batch-"))
    try:
        t_write, files = _timed(lambda: write_mseed_files(
            work / "in", n_files, n_channels=8, duration_s=0.1, bursts_per_file=10, seed=1))
        size_mb = sum(p.stat().st_size for p in files) / 1e6
        read(str(files[0]))  # ObsPy's imports and plugin look-up out of the anchor
        # each stream dropped before the next read (a list of all 200 would time fresh memory)
        t_read, _ = _timed(lambda: [len(read(str(p))) for p in files])
        kw = {"task": task, "post": post, "window": 1.0, "progress": False}
        _warm(task, str(files[0]))  # first-call imports/JIT out of the timings, here ...
        # the chain alone, no engine: a plain loop over the files (parts, merge, events and
        # activity not included), to split process time into chain and engine
        settings = {"picker": None, "threshold_db": None}
        t_chain, _ = _timed(lambda: [task(str(p), settings) for p in files])
        # the cluster aekit itself starts for --workers 2 (aekit.batch_exec.dask_client)
        t0 = time.perf_counter()
        with dask_client(2) as client:
            client.wait_for_workers(2)
            t_start = time.perf_counter() - t0
            client.run(_warm, task, str(files[0]))  # ... and in every worker
            # alternate 1 and 2 workers and keep the best of each: the machine is shared, and
            # the minimum is the least disturbed measurement of the same work
            runs1, runs2, ceil1, ceil2 = [], [], [], []
            for r in range(args.repeats):
                t1, s1 = _timed(lambda r=r: process(work / "in", work / f"w1_{r}", **kw))
                t2, _ = _timed(lambda r=r: process(work / "in", work / f"w2_{r}",
                                                   scheduler=client, **kw))
                runs1.append(t1)
                runs2.append(t2)
                # what the machine offers right now: the same fixed CPU work (16 equal numpy
                # tasks) sequentially here and on the two workers
                ceil1.append(_timed(lambda: [_burn(i) for i in range(16)])[0])
                ceil2.append(_timed(lambda: client.gather(
                    [client.submit(_burn, i, pure=False) for i in range(16)]))[0])
            t1, t2 = min(runs1), min(runs2)
            identical = all(_same(work / "w1_0", work / d) for d in
                            [f"w1_{r}" for r in range(args.repeats)]
                            + [f"w2_{r}" for r in range(args.repeats)])
            # per-task overhead: a task that does nothing, grouped as process groups it
            noop = write_noop_inputs(work / "noop", n_noop)
            nkw = {"task": noop_task, "post": simple_post, "progress": False}
            tn1, _ = _timed(lambda: process(noop, work / "n1", **nkw))
            tn2, _ = _timed(lambda: process(noop, work / "n2", scheduler=client, **nkw))
            tr1, _ = _timed(lambda: process(noop, work / "n1", **nkw))  # all resumed
            td, _ = _timed(lambda: client.gather(
                [client.submit(_empty, i, pure=False) for i in range(n_noop)]))
        t2_incl = t2 + t_start
        result = {
            "what": "aekit process, 1 vs 2 workers (LocalCluster, 1 thread each) on synthetic "
                    "MiniSEED recorder files; timings are ratios measured side by side in one "
                    "run on a shared 2-core machine",
            "chain": {"task": task_name, "post": post_name},
            "files": {"n": n_files, "channels": 8, "fs_hz": 1e6, "duration_s": 0.1,
                      "total_mb": round(size_mb, 2), "format": "MiniSEED STEIM2"},
            "seconds": {
                "write_inputs": t_write,
                "obspy_read_only": t_read,
                "chain_loop_only": t_chain,
                "process_workers_1": t1,
                "process_workers_2": t2,
                "cluster_startup": t_start,
                "process_workers_2_incl_startup": t2_incl,
                "process_workers_1_all_repeats": runs1,
                "process_workers_2_all_repeats": runs2,
            },
            "repeats": args.repeats,
            "load_average_1min_at_start": load0,
            "speedup_2_workers": t1 / t2,
            "speedup_ceiling_same_moment": min(ceil1) / min(ceil2),
            "ceiling_seconds": {"sequential": ceil1, "two_workers": ceil2},
            "speedup_2_workers_incl_startup": t1 / t2_incl,
            "process_w1_over_read": t1 / t_read,
            "engine_share_of_w1": (t1 - t_chain) / t1,
            "identical_tables_1_vs_2_workers": identical,
            "n_hits": s1.n_hits, "n_events": s1.n_events,
            "per_task_overhead_ms": {
                "n_tasks": n_noop,
                "aekit_in_process": 1e3 * tn1 / n_noop,
                "aekit_dask_2_workers": 1e3 * tn2 / n_noop,
                "aekit_resume_check": 1e3 * tr1 / n_noop,
                "dask_submit_gather_empty_task": 1e3 * td / n_noop,
            },
            "versions": {**versions(), "distributed": distributed.__version__},
            "command": "python -m benchmarks.bench_batch" + (" --quick" if args.quick else ""),
        }
    finally:
        shutil.rmtree(work, ignore_errors=True)
    DOCS.mkdir(exist_ok=True)
    (DOCS / "bench_batch.json").write_text(json.dumps(result, indent=2) + "\n")
    _plot(result, DOCS / "bench_batch.png")
    print(json.dumps({k: result[k] for k in ("seconds", "speedup_2_workers",
                                             "speedup_ceiling_same_moment",
                                             "identical_tables_1_vs_2_workers",
                                             "per_task_overhead_ms")}, indent=2))
    return result


def _burn(i: int) -> float:
    """Fixed CPU work (~0.1 s): the yardstick of the parallelism the machine has to offer."""
    x = np.random.default_rng(i).random(1_000_000)
    for _ in range(20):
        x = np.sqrt(x * x + 1.0) - 0.5
    return float(x[0])


def _empty(i):
    return i


def _warm(task, path: str) -> None:
    task(path, {"picker": None, "threshold_db": None})


def write_noop_inputs(d: Path, n: int) -> list[Path]:
    d.mkdir(parents=True)
    paths = [d / f"f{i:05d}.mseed" for i in range(n)]
    for p in paths:
        p.write_bytes(b"x")
    return paths


def _plot(r: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
    s = r["seconds"]
    labels = ["obspy.read\nonly (anchor)", "chain loop\n(no engine)", "process\n1 worker",
              "process\n2 workers", "2 workers +\ncluster start"]
    vals = [s["obspy_read_only"], s.get("chain_loop_only", float("nan")),
            s["process_workers_1"], s["process_workers_2"], s["process_workers_2_incl_startup"]]
    colors = ["0.6", "0.8", "C0", "C1", "C1"]
    bars = a1.bar(labels, vals, color=colors)
    bars[4].set_alpha(0.5)
    for b, v in zip(bars, vals, strict=True):
        a1.text(b.get_x() + b.get_width() / 2, v, f"{v:.1f} s", ha="center", va="bottom",
                fontsize=8)
    a1.set_ylabel("wall time, s")
    a1.tick_params(axis="x", labelsize=8)
    a1.set_title(f"{r['files']['n']} files x {r['files']['channels']} ch, 1 MHz "
                 f"({r['files']['total_mb']:.0f} MB): speed-up {r['speedup_2_workers']:.2f}x\n"
                 f"(fixed CPU work at the same moment: {r['speedup_ceiling_same_moment']:.2f}x; "
                 f"load average {r['load_average_1min_at_start']:.1f} on 2 cores)", fontsize=9)
    o = r["per_task_overhead_ms"]
    labels2 = ["dask empty\ntask (anchor)", "aekit\nin-process", "aekit on dask\n2 workers",
               "aekit resume\ncheck"]
    vals2 = [o["dask_submit_gather_empty_task"], o["aekit_in_process"],
             o["aekit_dask_2_workers"], o["aekit_resume_check"]]
    bars2 = a2.bar(labels2, vals2, color=["0.6", "C0", "C1", "C2"])
    for b, v in zip(bars2, vals2, strict=True):
        a2.text(b.get_x() + b.get_width() / 2, v, f"{v:.2g} ms", ha="center", va="bottom",
                fontsize=8)
    # the values span less than a factor 10: a linear axis reads better than a log one
    a2.set_ylabel("overhead per input file, ms")
    a2.tick_params(axis="x", labelsize=8)
    a2.set_title(f"per-file overhead of the engine, {o['n_tasks']} no-op inputs", fontsize=9)
    fig.suptitle("aekit batch: timings are ratios measured side by side in one run "
                 "(shared 2-core machine)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
