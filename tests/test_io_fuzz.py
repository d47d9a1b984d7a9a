"""Fuzz aekit.read with mutated real recorder files: only InputError may escape, nothing hangs.

500 inputs: bit flips, byte overwrites, truncations, insertions and deletions of real .tradb
(FLAC and raw blobs), MiniSEED, SAC, SEG-2, GSE2 and TSPAIR files, under their own names.
"""

from __future__ import annotations

import contextlib
import shutil
import signal
import time
from pathlib import Path

import numpy as np
import obspy
import pytest
from obspy import Stream, Trace, UTCDateTime

import aekit
from aekit.errors import InputError

DATA = Path(__file__).parent / "data" / "vallen"
PER_INPUT_S = 10.0  # generous on a loaded machine; typical reads take milliseconds


@contextlib.contextmanager
def _deadline(seconds: float):
    def _raise(signum, frame):
        raise TimeoutError(f"aekit.read took more than {seconds} s")

    old = signal.signal(signal.SIGALRM, _raise)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def _seeds(tmp: Path) -> list[Path]:
    out = [tmp / "raw.tradb", tmp / "flac.tradb"]
    shutil.copy(DATA / "signal-raw.tradb", out[0])
    shutil.copy(DATA / "signal-flac.tradb", out[1])
    rng = np.random.default_rng(0)
    tr = Trace(data=rng.integers(-500, 500, 3000).astype(np.int32))
    tr.stats.sampling_rate = 1e6
    tr.stats.starttime = UTCDateTime(2026, 1, 1)
    tr.stats.station, tr.stats.channel = "AE", "001"
    for fmt, ext in (("MSEED", "mseed"), ("SAC", "sac"), ("TSPAIR", "ascii")):
        p = tmp / f"seed.{ext}"
        Stream([tr.copy()]).write(str(p), format=fmt)
        out.append(p)
    slow = tr.copy()
    slow.stats.sampling_rate = 100.0
    p = tmp / "seed.gse2"
    slow.write(str(p), format="GSE2")
    out.append(p)
    seg2 = (Path(obspy.__file__).parent / "io" / "seg2" / "tests" / "data"
            / "20180307_031245000.0.seg2")
    p = tmp / "seed.seg2"
    shutil.copy(seg2, p)
    out.append(p)
    return out


def _mutate(raw: bytes, rng: np.random.Generator) -> bytes:
    b = bytearray(raw)
    kind = int(rng.integers(0, 5))
    if kind == 0:  # flip 1-8 bits anywhere, biased to the header
        for _ in range(int(rng.integers(1, 9))):
            i = int(rng.integers(0, min(len(b), 4096) if rng.random() < 0.7 else len(b)))
            b[i] ^= 1 << int(rng.integers(0, 8))
    elif kind == 1:  # overwrite a run with random bytes
        i = int(rng.integers(0, len(b)))
        k = int(rng.integers(1, 64))
        b[i : i + k] = rng.bytes(k)
    elif kind == 2:  # truncate
        b = b[: int(rng.integers(0, len(b)))]
    elif kind == 3:  # insert bytes
        i = int(rng.integers(0, len(b)))
        b[i:i] = rng.bytes(int(rng.integers(1, 32)))
    else:  # delete a run
        i = int(rng.integers(0, len(b)))
        del b[i : i + int(rng.integers(1, 256))]
    return bytes(b)


@pytest.mark.slow
def test_fuzzed_inputs_raise_only_input_error(tmp_path):
    seeds = _seeds(tmp_path)
    raws = {p: p.read_bytes() for p in seeds}
    for p in seeds:  # the seeds themselves are valid
        assert len(aekit.read(p)) >= 1
    rng = np.random.default_rng(20261214)
    outcomes = {"read": 0, "InputError": 0}
    slowest = 0.0
    n = 500
    for k in range(n):
        src = seeds[k % len(seeds)]
        path = tmp_path / f"m{k:03d}{src.suffix}"
        path.write_bytes(_mutate(raws[src], rng))
        t0 = time.perf_counter()
        try:
            with _deadline(PER_INPUT_S):
                st = aekit.read(path)
            outcomes["read"] += 1
            for tr in st:  # what is returned honours the contract
                assert np.isfinite(tr.data).all() and tr.stats.npts > 0
                assert isinstance(tr.stats.aekit.start_ns, int)
        except InputError as exc:
            outcomes["InputError"] += 1
            assert path.name in str(exc) and "\n" not in str(exc)
        slowest = max(slowest, time.perf_counter() - t0)
        path.unlink()
    assert sum(outcomes.values()) == n
    assert outcomes["InputError"] > n // 10  # the mutations do break files
    assert slowest < PER_INPUT_S
