"""``aekit process`` as a command: one-line summary, exit code 3, and resume after SIGKILL.

The CLI runs on the stand-in chain of aekit.batch_testing through its plug-in hooks
(AEKIT_PROCESS_TASK / AEKIT_PROCESS_POST), so the test is about the batch machinery.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from aekit.batch import process
from aekit.batch_parts import part_is_valid
from aekit.batch_testing import simple_post, threshold_hits, write_mseed_files
from aekit.cli import main
from aekit.tables import read_metadata

N_FILES = 14
OUTPUTS = ("hits.parquet", "events.parquet", "activity.csv", "failures.csv")


def _env(task="slow_threshold_hits", delay="0.12"):
    env = {k: v for k, v in os.environ.items() if k != "DASK_SCHEDULER_ADDRESS"}
    env["AEKIT_PROCESS_TASK"] = f"aekit.batch_testing:{task}"
    env["AEKIT_PROCESS_POST"] = "aekit.batch_testing:simple_post"
    env["AEKIT_TEST_TASK_DELAY"] = delay
    return env


def _cli(*args):
    return [sys.executable, "-m", "aekit.cli", "process", *map(str, args),
            "--window", "0.01", "--no-progress"]


@pytest.fixture(scope="module")
def recs(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("recs")
    write_mseed_files(d, N_FILES, seed=3)
    return d


@pytest.fixture(scope="module")
def reference(recs, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ref")
    s = process(recs, out, task=threshold_hits, post=simple_post, window=0.01, progress=False)
    assert s.exit_code == 0
    return out


@pytest.mark.slow
def test_cli_killed_mid_batch_resumes_and_matches(recs, reference, tmp_path):
    out = tmp_path / "out"
    parts = out / "parts"
    proc = subprocess.Popen(_cli(recs, "-o", out), env=_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            if parts.is_dir() and len(list(parts.glob("*.parquet"))) >= 4:
                break
            time.sleep(0.005)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    done = sorted(parts.glob("*.parquet"))
    assert 4 <= len(done) < N_FILES  # killed in the middle of the batch
    # nothing half-written under a final name: every part is complete, no table yet
    for p in done:
        assert read_metadata(p)["part"]["n_hits"] >= 0
        assert part_is_valid(p, read_metadata(p)["part"]["key"])
    assert not any((out / name).exists() for name in OUTPUTS)
    again = subprocess.run(_cli(recs, "-o", out), env=_env(delay="0"), capture_output=True,
                           text=True, timeout=120)
    assert again.returncode == 0, again.stderr
    assert f"{len(done)} resumed" in again.stdout
    assert len(again.stdout.strip().splitlines()) == 1
    for name in OUTPUTS:
        assert (out / name).read_bytes() == (reference / name).read_bytes(), name
    assert not list(out.rglob(".*.tmp"))  # leftovers of the killed writes are cleaned


def _hooks(monkeypatch):
    for k, v in _env(task="threshold_hits", delay="0").items():
        if k.startswith("AEKIT_"):
            monkeypatch.setenv(k, v)


def test_cli_exit_code_3_when_an_input_fails(recs, tmp_path, monkeypatch, capsys):
    _hooks(monkeypatch)
    bad = tmp_path / "bad.mseed"
    bad.write_bytes(b"not miniseed" * 10)
    files = sorted(recs.glob("*.mseed"))[:3]
    code = main(["process", *map(str, files), str(bad), "-o", str(tmp_path / "o"),
                 "--window", "0.01", "--no-progress"])
    out = capsys.readouterr()
    assert code == 3, out.err
    assert "4 file(s) (1 failed)" in out.out and len(out.out.strip().splitlines()) == 1
    assert "failures.csv" in out.err
    text = (tmp_path / "o" / "failures.csv").read_text().splitlines()
    assert text[0] == "file,error_type,message,attempts" and "bad.mseed" in text[1]


def test_cli_usage_errors_are_one_line_exit_2(recs, tmp_path, monkeypatch, capsys):
    _hooks(monkeypatch)
    code = main(["process", str(tmp_path / "nope.mseed"), "-o", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "nope.mseed" in err[0]
    code = main(["process", str(recs), "-o", str(tmp_path / "o"), "--workers", "2",
                 "--scheduler", "tcp://127.0.0.1:1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--scheduler" in err[0]
    monkeypatch.setenv("AEKIT_PROCESS_TASK", "aekit.batch_testing:no_such_task")
    code = main(["process", str(recs), "-o", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and "AEKIT_PROCESS_TASK" in err[0]


@pytest.mark.slow
def test_cli_with_workers_killed_mid_batch_leaves_no_process_and_resumes(
    recs, reference, tmp_path
):
    psutil = pytest.importorskip("psutil")
    pytest.importorskip("distributed")
    out = tmp_path / "out"
    parts = out / "parts"
    proc = subprocess.Popen([*_cli(recs, "-o", out), "--workers", "2"], env=_env(delay="0.3"),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and proc.poll() is None:
            if parts.is_dir() and len(list(parts.glob("*.parquet"))) >= 2:
                break
            time.sleep(0.01)
        children = psutil.Process(proc.pid).children(recursive=True)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert len(children) >= 2  # the two worker processes (and multiprocessing's helpers)
    # the workers notice their parent's death and exit: nothing is left running
    _, alive = psutil.wait_procs(children, timeout=30)
    for p in alive:  # pragma: no cover - only if the test fails
        p.kill()
    assert not alive
    assert len(list(parts.glob("*.parquet"))) < N_FILES
    again = subprocess.run(_cli(recs, "-o", out), env=_env(delay="0"), capture_output=True,
                           text=True, timeout=120)
    assert again.returncode == 0, again.stderr
    for name in OUTPUTS:
        assert (out / name).read_bytes() == (reference / name).read_bytes(), name
