"""Issue 10 fuzz: >= 500 corrupted recorder files through ``aekit.read`` and ``aekit.process``.

Mutations of small valid files of every format (truncation, bit flips, random and zeroed
blocks, header bytes, duplicated and inserted bytes; tests/faults_util.py). Must hold:

- only :class:`aekit.errors.AekitError` subclasses leave ``aekit.read`` (anything else is a bug);
- no input hangs: reads and the batch run in a forked child under a watchdog that fails the
  test naming the input that makes no progress for ``PER_INPUT_S``;
- in one batch with the corrupted files, the valid files are processed in full: their hits
  equal those of a batch of the valid files alone, and every failure is an AekitError.
"""

from __future__ import annotations

import multiprocessing as mp
import sqlite3
import time
import traceback
import warnings
from pathlib import Path

import faults_util as fu
import numpy as np
import pandas as pd
import pytest

import aekit
import aekit.errors as E
from aekit.batch import detect_file

PER_INPUT_S = 20.0  # generous on a loaded 2-core machine; a good file reads in < 0.5 s
N_PER_FORMAT = 86  # 6 formats x 86 = 516 corrupted inputs
AEKIT_ERRORS = {n for n in dir(E) if isinstance(getattr(E, n), type)
                and issubclass(getattr(E, n), E.AekitError)}

pytestmark = pytest.mark.slow


def _small_tradb(path: Path) -> Path:
    """The vallenae example database cut to one record (fast to decode and pick)."""
    fu.write_valid("TRADB", path)
    con = sqlite3.connect(path)
    keep = con.execute("SELECT MIN(SetID) FROM tr_data").fetchone()[0]
    con.execute("DELETE FROM tr_data WHERE SetID != ?", (keep,))
    con.commit()
    con.execute("VACUUM")
    con.close()
    return path


def _make_inputs(root: Path) -> tuple[dict[str, Path], list[Path]]:
    valid_dir, bad_dir = root / "valid", root / "bad"
    valid_dir.mkdir(parents=True)
    bad_dir.mkdir()
    valid = {}
    for fmt, ext in fu.EXTENSIONS.items():
        p = valid_dir / f"valid_{fmt.lower()}{ext}"
        valid[fmt] = _small_tradb(p) if fmt == "TRADB" else fu.write_valid(fmt, p)
    rng = np.random.default_rng(20261214)
    bad: list[Path] = []
    for fmt, src in valid.items():
        raw = src.read_bytes()
        for k in range(N_PER_FORMAT):
            kind = fu.MUTATIONS[k % len(fu.MUTATIONS)]
            p = bad_dir / f"{fmt.lower()}_{k:03d}_{kind}{src.suffix}"
            p.write_bytes(fu.mutate(raw, kind, rng))
            bad.append(p)
    return valid, bad


def _classify(fn, arg) -> str:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            fn(arg)
        return "ok"
    except E.AekitError as exc:
        if "\n" in str(exc):
            return f"MULTILINE {type(exc).__name__}: {exc!r}"
        return type(exc).__name__
    except BaseException as exc:  # the bug this test hunts
        tb = traceback.format_exc(limit=-3).replace("\n", " | ")
        return f"ESCAPED {type(exc).__name__}: {str(exc)[:200]} @ {tb[-600:]}"


def _child_read(paths: list[str], conn) -> None:
    for i, p in enumerate(paths):
        conn.send(("start", i))
        t = time.perf_counter()
        out = _classify(aekit.read, p)
        conn.send(("done", i, out, time.perf_counter() - t))
    conn.send(("end",))
    conn.close()


def _watch(target, args, n: int, names: list[str], extra: list | None = None
           ) -> tuple[list[str], list[float]]:
    """Run ``target`` in a forked child; fail if one input takes longer than PER_INPUT_S."""
    ctx = mp.get_context("fork")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=target, args=(*args, child), daemon=True)
    proc.start()
    child.close()
    outcomes: list[str] = [""] * n
    times = [0.0] * n
    current = None
    try:
        while True:
            if not parent.poll(PER_INPUT_S):
                where = names[current] if current is not None else "(before the first input)"
                pytest.fail(f"no progress for {PER_INPUT_S} s on {where}: hang")
            msg = parent.recv()
            if msg[0] == "start":
                current = msg[1]
            elif msg[0] == "done":
                outcomes[msg[1]], times[msg[1]] = msg[2], msg[3]
            elif msg[0] == "summary" and extra is not None:
                extra.append(msg[1:])
            else:
                break
    except EOFError:
        pytest.fail(f"child died on {names[current] if current is not None else '?'}")
    finally:
        proc.join(5)
        if proc.is_alive():
            proc.kill()
    return outcomes, times


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    return _make_inputs(tmp_path_factory.mktemp("fuzz"))


def test_fuzz_read_only_aekit_errors_and_no_hang(inputs):
    valid, bad = inputs
    paths = [str(p) for p in [*valid.values(), *bad]]
    assert len(bad) >= 500
    outcomes, times = _watch(_child_read, (paths,), len(paths), paths)
    escaped = [f"{p}: {o}" for p, o in zip(paths, outcomes, strict=True)
               if o != "ok" and o not in AEKIT_ERRORS]
    assert not escaped, "\n".join(escaped[:20])
    assert outcomes[: len(valid)] == ["ok"] * len(valid)
    # the mutations are not all harmless: most corrupted files must be refused
    n_err = sum(o != "ok" for o in outcomes[len(valid):])
    assert n_err > 0.4 * len(bad), n_err
    per_fmt = pd.Series(outcomes[len(valid):], index=[Path(p).name.split("_")[0] for p in bad])
    for fmt in (f.lower() for f in fu.EXTENSIONS):
        assert (per_fmt[fmt] != "ok").any(), fmt
    assert max(times) < PER_INPUT_S


def _hits_of(df: pd.DataFrame, files: list[str]) -> pd.DataFrame:
    cols = ["file", "channel", "record", "onset_ns", "amplitude_v", "energy_eu"]
    out = df[df["file"].isin(files)][cols].sort_values(["file", "channel", "record", "onset_ns"])
    return out.reset_index(drop=True)


def _child_process(paths: list[str], out: str, conn) -> None:
    """aekit.process in the child; the task reports each input's start and end to the parent."""
    global _CONN
    _CONN = conn
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = aekit.process(paths, out, retries=0, task=watched_detect_file)
    conn.send(("summary", s.n_files, s.n_failed, s.failures.to_dict(orient="list")))
    conn.send(("end",))
    conn.close()


_CONN = None


def watched_detect_file(path: str, settings):
    """``aekit.batch.detect_file`` under the parent's watchdog (per-input time limit)."""
    i = _INDEX[path]
    _CONN.send(("start", i))
    t = time.perf_counter()
    try:
        return detect_file(path, settings)
    finally:
        _CONN.send(("done", i, "", time.perf_counter() - t))


_INDEX: dict[str, int] = {}


def test_fuzz_process_valid_files_in_full(inputs, tmp_path):
    valid, bad = inputs
    files = [str(p) for p in valid.values()]
    ref = aekit.process(files, tmp_path / "ref", retries=0)
    assert ref.n_failed == 0 and ref.n_hits >= len(files)
    paths = [str(Path(p).absolute()) for p in [*valid.values(), *bad]]
    _INDEX.clear()
    _INDEX.update({p: i for i, p in enumerate(paths)})
    summary: list = []
    _, times = _watch(_child_process, (paths, str(tmp_path / "mixed")), len(paths), paths,
                      summary)
    n_files, n_failed, failures = summary[0]
    fails = pd.DataFrame(failures)
    assert n_files == len(bad) + len(valid) and n_failed == len(fails)
    assert not set(fails["file"]) & {str(Path(f).absolute()) for f in files}  # none failed
    assert set(fails["error_type"]) <= AEKIT_ERRORS, fails[~fails["error_type"].isin(
        AEKIT_ERRORS)].to_string()[:3000]
    assert fails["message"].str.len().gt(0).all()
    assert len(fails) > 0.4 * len(bad)
    hits = aekit.read_table(tmp_path / "mixed" / "hits.parquet")
    pd.testing.assert_frame_equal(_hits_of(hits, files), _hits_of(
        aekit.read_table(tmp_path / "ref" / "hits.parquet"), files))
    failures_csv = pd.read_csv(tmp_path / "mixed" / "failures.csv")
    assert len(failures_csv) == len(fails)
    assert max(times) < PER_INPUT_S
