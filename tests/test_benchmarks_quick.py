"""Issue 9: the headline speed ratios hold, measured side by side in this run (never absolute).

A reduced in-process version of the benchmarks (the full ones: ``python -m benchmarks all
[--quick]``, docs/performance.md). Each ratio is best-of-N of interleaved timings of aekit and
its anchor on the same input; the bound is a generous fraction of the ratio measured by the
benchmark (in brackets), so that a loaded 2-core machine does not flip it but a lost
vectorisation does.
"""

from __future__ import annotations

import importlib
import time
import warnings

import numpy as np
import pytest

import aekit
import cdm
from benchmarks import __main__ as runner

pytestmark = pytest.mark.slow
TRADB = "tests/data/vallen/sample.tradb"


def _ratio(anchor, ours, rounds: int = 3) -> float:
    """min time of ``anchor`` / min time of ``ours``, interleaved so load hits both alike."""
    ta, to = [], []
    for _ in range(rounds):
        t = time.perf_counter()
        anchor()
        ta.append(time.perf_counter() - t)
        t = time.perf_counter()
        ours()
        to.append(time.perf_counter() - t)
    return min(ta) / min(to)


def test_records_engine_vs_strain_stepping():
    # docs/cdm.md: records is 1e3-1e4 x faster than stepping at an unbiased step; at the
    # coarse d_eps = 1e-4 used here about 300 x
    p = cdm.Params.preset("paper")
    r = _ratio(lambda: cdm.simulate(p, 0.05, seed=1, method="stepped", d_eps=1e-4),
               lambda: cdm.simulate(p, 0.05, seed=1, method="records"), rounds=2)
    assert r > 30, r


def test_default_picker_vs_obspy_aic_simple():
    # bench_pickers: default picker ~2.7 x faster than a per-record loop of ObsPy's aic_simple
    from obspy.signal.trigger import aic_simple

    from aekit.pickers import synthetic_burst

    rng = np.random.default_rng(0)
    x = synthetic_burst(4096, 10e6, rng.uniform(1500, 2500, 100), 20.0, rng)
    aekit.pick(x, 10e6)  # warm-up (imports, caches)
    r = _ratio(lambda: [np.argmin(aic_simple(row)) for row in x], lambda: aekit.pick(x, 10e6))
    assert r > 1.0, r


def test_xmin_scan_vs_powerlaw():
    # powerlaw's xmin scan is O(n^2)-ish in Python; aekit's numpy scan ~19 x faster at n = 3000
    import powerlaw

    x = np.random.default_rng(1).pareto(1.5, 3000) + 1.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a = aekit.fit_power_law(x, xmin="auto")
        b = powerlaw.Fit(x, verbose=False)
        r = _ratio(lambda: powerlaw.Fit(x, verbose=False).alpha,
                   lambda: aekit.fit_power_law(x, xmin="auto"), rounds=2)
    assert r > 3, r
    assert a.alpha == pytest.approx(b.alpha, abs=0.05)  # and the same answer


def test_checked_read_costs_no_more_than_obspy_read():
    import obspy

    aekit.read(TRADB)
    r = _ratio(lambda: obspy.read(TRADB), lambda: aekit.read(TRADB), rounds=5)
    assert r > 0.5, r


def test_every_benchmark_module_has_a_main():
    names = runner.available()
    assert "stability" in names and len(names) >= 7
    for name in names:
        mod = importlib.import_module(runner.module_of(name))
        assert callable(getattr(mod, "main", None)), name


def test_runner_rejects_unknown_names():
    with pytest.raises(SystemExit) as e:
        runner.main(["nosuch"])
    assert e.value.code == 2


def test_headline_extraction():
    data = {"speedup_2_workers": 1.3, "duration_s": 0.1, "files": {"mseed": {
        "ratio_aekit_vs_obspy": 0.6}}, "runs": [{"ratio_engine": 300.0}], "flag": True}
    got = dict(runner.headline(data))
    assert got == {"speedup_2_workers": 1.3, "files.mseed.ratio_aekit_vs_obspy": 0.6,
                   "runs[0].ratio_engine": 300.0}


def test_lookup_of_curated_headlines():
    data = {"a": [{"b": 1.0}, {"b": 2.0}], "c": {"d": 3}}
    assert runner.lookup(data, "a[-1].b") == 2.0
    assert runner.lookup(data, "c.d") == 3
    assert runner.lookup(data, "a[5].b") is None and runner.lookup(data, "x.y") is None


def test_every_benchmark_runs_in_quick_mode(tmp_path):
    """Issue 9: ``python -m benchmarks all --quick`` runs every benchmark to the end (CI check).

    Quick outputs go to $TMPDIR/aekit-bench-quick (here a temporary directory); the published
    full-mode results in docs/ are put back by the runner.
    """
    import json
    import os
    import subprocess
    import sys

    env = {**os.environ, "TMPDIR": str(tmp_path)}
    out = subprocess.run(
        [sys.executable, "-m", "benchmarks", "all", "--quick"],
        cwd=runner.ROOT, env=env, capture_output=True, text=True, timeout=1200,
    )
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    summary = json.loads((tmp_path / "aekit-bench-quick" / "bench_all.json").read_text())
    runs = summary["runs"] if isinstance(summary, dict) and "runs" in summary else summary
    statuses = {r["name"]: r["status"] for r in runs}
    assert set(statuses) == set(runner.available()), statuses
    assert all(s == "ok" for s in statuses.values()), statuses
