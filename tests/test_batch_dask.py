"""aekit.process and aekit.sweep on a real dask LocalCluster (two worker processes, loopback).

Same tables as the in-process run (byte for byte), a worker killed in the middle of a batch
(its tasks rerun elsewhere), and an input that kills its worker every time (listed as failed,
the batch completes); a sweep gives the same catalogs and summary as in-process.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import threading
import time
from pathlib import Path

import pytest

distributed = pytest.importorskip("distributed")
import cloudpickle  # noqa: E402  (installed with distributed)
import dask  # noqa: E402
from batch_util import assert_same_outputs, run_stand_in  # noqa: E402

from aekit.batch import process  # noqa: E402
from aekit.batch_testing import (  # noqa: E402
    slow_threshold_hits,
    threshold_hits,
    write_mseed_files,
)
from aekit.errors import ParameterError  # noqa: E402

# the crash task below lives in this test module: ship it by value to the workers
cloudpickle.register_pickle_by_value(sys.modules[__name__])

N_FILES = 16


@pytest.fixture(scope="module")
def cluster():
    # one lost worker per task is tolerated, a second one gives KilledWorker (faster test)
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
        cl = distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
            host="127.0.0.1", silence_logs=50,
        )
    with distributed.Client(cl) as client:
        yield client
    cl.close()


@pytest.fixture(scope="module")
def recs(tmp_path_factory) -> list[Path]:
    return write_mseed_files(tmp_path_factory.mktemp("recs"), N_FILES, seed=5)


@pytest.fixture(scope="module")
def reference(recs, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ref")
    assert run_stand_in(recs, out).exit_code == 0
    return out


def _wait_workers(client, n=2, timeout=60.0):
    client.wait_for_workers(n, timeout=timeout)


def test_two_workers_give_the_in_process_tables(cluster, recs, reference, tmp_path):
    _wait_workers(cluster)
    summary = run_stand_in(recs, tmp_path, scheduler=cluster)
    assert summary.backend == "dask" and summary.n_failed == 0
    assert_same_outputs(tmp_path, reference)
    info = json.loads((tmp_path / "summary.json").read_text())
    assert info["workers"] == 2 and info["backend"] == "dask" and "distributed" in info["versions"]
    # through the address too (a fresh client is opened and closed by process), resuming
    addr = cluster.scheduler.address
    again = run_stand_in(recs, tmp_path, scheduler=addr)
    assert again.backend == "dask" and again.n_resumed == N_FILES
    assert_same_outputs(tmp_path, reference)


def test_scheduler_file_and_environment_variable(cluster, recs, reference, tmp_path,
                                                 monkeypatch):
    addr = cluster.scheduler.address
    sf = tmp_path / "scheduler.json"
    sf.write_text(json.dumps({"type": "Scheduler", "address": addr}))
    out = tmp_path / "o"
    a = run_stand_in(recs[:4], out, scheduler_file=sf)
    assert a.backend == "dask" and a.n_failed == 0
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", addr)
    b = run_stand_in(recs[:4], tmp_path / "e")
    assert b.backend == "dask" and b.n_hits == a.n_hits
    assert_same_outputs(out, tmp_path / "e")
    with pytest.raises(ParameterError, match="scheduler"):
        run_stand_in(recs[:1], tmp_path / "x", scheduler="tcp://127.0.0.1:9", scheduler_file=sf)


def test_killed_worker_mid_batch_gives_the_same_tables(cluster, recs, reference, tmp_path):
    _wait_workers(cluster)
    pids = cluster.run(os.getpid)
    assert len(pids) == 2
    victim = sorted(pids.values())[0]
    parts = tmp_path / "parts"
    killed = threading.Event()

    def killer():
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if parts.is_dir() and len(list(parts.glob("*.parquet"))) >= 3:
                os.kill(victim, signal.SIGKILL)
                killed.set()
                return
            time.sleep(0.01)

    th = threading.Thread(target=killer, daemon=True)
    th.start()
    summary = run_stand_in(recs, tmp_path, scheduler=cluster, task=slow_threshold_hits)
    th.join()
    assert killed.is_set()
    assert summary.n_failed == 0 and summary.n_files == N_FILES
    assert len(list(parts.glob("*.parquet"))) == N_FILES
    # the slow task computes the same hits as the plain one: byte-identical tables
    assert_same_outputs(tmp_path, reference)
    _wait_workers(cluster)  # the nanny restarted the victim
    assert victim not in cluster.run(os.getpid).values()


def test_real_chain_two_workers_same_bytes(cluster, recs, tmp_path):
    from aekit.batch import detect_file

    _wait_workers(cluster)
    files = recs[:6]
    local = process(files, tmp_path / "a", task=detect_file, window=0.01, progress=False)
    dist = process(files, tmp_path / "b", task=detect_file, window=0.01, progress=False,
                   scheduler=cluster)
    assert local.n_hits == dist.n_hits > 0 and dist.backend == "dask"
    assert_same_outputs(tmp_path / "a", tmp_path / "b")


def test_sweep_on_two_workers_matches_in_process(cluster, tmp_path):
    import cdm
    from aekit.batch_testing import stand_in_simulate
    from aekit.sweep import run_sweep

    base = cdm.Params.preset("paper", N0=300)
    kw = {"replicates": 4, "seed": 2026, "simulate": stand_in_simulate, "progress": False}
    local = run_sweep(base, {"K": [10, 13, 25]}, tmp_path / "a", **kw)
    dist = run_sweep(base, {"K": [10, 13, 25]}, tmp_path / "b", scheduler=cluster, **kw)
    assert dist.backend == "dask" and dist.n_failed == local.n_failed == 4  # K = 13 fails
    assert (tmp_path / "a" / "summary.csv").read_bytes() == (
        tmp_path / "b" / "summary.csv").read_bytes()
    names = sorted(p.name for p in (tmp_path / "a" / "runs").glob("*.parquet"))
    assert len(names) == 8
    for name in names:
        assert (tmp_path / "a" / "runs" / name).read_bytes() == (
            tmp_path / "b" / "runs" / name).read_bytes()


def crash_task(path, settings):
    """Kills its worker process on rec_00004 (like a decoder segfault); else the stand-in."""
    if path.endswith("rec_00004.mseed"):
        os._exit(13)
    return threshold_hits(path, settings)


@pytest.mark.slow
def test_input_that_kills_its_worker_is_listed_and_the_rest_completes(
    cluster, recs, reference, tmp_path
):
    _wait_workers(cluster)
    # no lost worker tolerated per task: the crash costs two worker restarts, not four
    # (the scheduler lives in this process: set its attribute for this test only)
    cluster.cluster.scheduler.allowed_failures = 0
    try:
        summary = run_stand_in(recs, tmp_path, scheduler=cluster, task=crash_task)
    finally:
        cluster.cluster.scheduler.allowed_failures = 1
    assert summary.n_failed == 1 and summary.exit_code == 3
    row = summary.failures.iloc[0]
    assert row["file"].endswith("rec_00004.mseed")
    assert row["error_type"] == "KilledWorker" and row["attempts"] == 2
    assert len(list((tmp_path / "parts").glob("*.parquet"))) == N_FILES - 1
    # (last test of the module: no wait for the nanny to bring the crashed worker back)
