"""A small stand-in chain for testing and benchmarking the batch engine.

- :func:`write_mseed_files`: synthetic multi-channel recorder files (MiniSEED, STEIM2 int32
  counts, 1 MHz by default) with decaying-sinusoid bursts in white noise; files follow each other
  in time like a recorder that rolls over to a new file.
- :func:`threshold_hits`: a task for :func:`aekit.process` (``task=``) that reads a file with
  ObsPy and finds threshold crossings, vectorised, giving a hits table with contract columns.
  It stands in for ``aekit.read`` + ``aekit.detect_hits`` where the test is about the engine
  (parts, merge, resume, workers), not about picking, and it costs a few ms per file, which
  makes the engine's own per-task overhead measurable.
- :func:`slow_threshold_hits`: the same, slowed down by ``AEKIT_TEST_TASK_DELAY`` seconds per
  file (default 0.2), so a test can kill a worker or the driver in the middle of a batch.
- :func:`simple_post`, :func:`noop_task`, :func:`stand_in_simulate`: stand-in events/activity,
  a task that does nothing (per-task overhead), and a stand-in ``cdm.simulate`` for sweeps.
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

__all__ = [
    "noop_task",
    "simple_post",
    "slow_threshold_hits",
    "stand_in_simulate",
    "threshold_hits",
    "write_mseed_files",
]

_START_NS = 1_700_000_000_000_000_000  # 2023-11-14T22:13:20Z, a round ms (MiniSEED keeps 100 us)


def write_mseed_files(
    out_dir: str | os.PathLike[str],
    n_files: int,
    *,
    fs: float = 1e6,
    n_channels: int = 4,
    duration_s: float = 0.05,
    bursts_per_file: int = 8,
    noise: float = 10.0,
    seed: int = 0,
    start_ns: int = _START_NS,
) -> list[Path]:
    """Write ``n_files`` MiniSEED files of ``n_channels`` traces each; return their paths.

    Parameters
    ----------
    out_dir : path
        Directory to write into (created).
    n_files : int
        Number of files; file k starts at ``start_ns + k * duration_s`` (rounded to 1 ms).
    fs : float
        Sampling rate, Hz.
    n_channels : int
        Traces per file (station codes CH1, CH2, ...).
    duration_s : float
        Length of each file, s.
    bursts_per_file : int
        Bursts per file; peak amplitudes follow a power law (exponent 2 density) from 20 noise
        levels up, arrival delayed by up to 40 us across channels.
    noise : float
        White-noise standard deviation, counts.
    seed : int
        Seed of the numpy Generator (files are reproducible).
    start_ns : int
        Start of the first file, integer ns since 1970 (a multiple of 1 ms).
    """
    from obspy import Stream, Trace, UTCDateTime

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    n = round(duration_s * fs)
    step_ns = round(duration_s * 1e3) * 1_000_000
    t = np.arange(n) / fs
    paths = []
    for k in range(n_files):
        onsets = np.sort(rng.uniform(0.05, 0.9, bursts_per_file)) * duration_s
        amps = 20 * noise / np.sqrt(rng.uniform(1e-4, 1.0, bursts_per_file))
        traces = []
        for ch in range(1, n_channels + 1):
            x = rng.normal(0.0, noise, n)
            delay = rng.uniform(0, 40e-6, bursts_per_file)
            for t_on, a, d in zip(onsets + delay, amps, delay, strict=True):
                i0 = int(t_on * fs)
                tau = t[i0:] - t[i0]
                seg = tau < 2e-3  # bursts last 2 ms at most
                x[i0 : i0 + seg.sum()] += (
                    a * (1 - np.exp(-tau[seg] / 20e-6)) * np.exp(-tau[seg] / 3e-4)
                    * np.sin(2 * np.pi * 150e3 * tau[seg])
                    * (1.0 - 0.1 * d / 40e-6)
                )
            tr = Trace(np.clip(np.round(x), -(2**30), 2**30).astype(np.int32))
            tr.stats.network = "AE"
            tr.stats.station = f"CH{ch}"
            tr.stats.channel = "HNZ"
            tr.stats.sampling_rate = fs
            tr.stats.starttime = UTCDateTime(ns=start_ns + k * step_ns)
            traces.append(tr)
        path = out / f"rec_{k:05d}.mseed"
        Stream(traces).write(str(path), format="MSEED", encoding="STEIM2", reclen=4096)
        paths.append(path)
    return paths


def threshold_hits(path: str, settings: Mapping[str, Any]) -> tuple[pd.DataFrame, int]:
    """Stand-in task: threshold-crossing hits of every trace of one file (vectorised).

    A hit starts at a sample with ``|x| >= threshold`` and ends when no crossing follows within
    the hit definition time (HDT, 200 us). Threshold: ``threshold_db`` in dB re 1 count
    (default 40 dB = 100 counts). Amplitudes in counts are reported as ``amplitude_v`` so the
    table has the contract columns; this is a test chain, not a calibrated one.
    """
    from obspy import read

    st = read(path)
    if len(st) == 0:
        raise ValueError(f"{path}: no traces")
    db = settings.get("threshold_db")
    thr = 10 ** ((40.0 if db is None else float(db)) / 20)
    t0_ns = min(int(tr.stats.starttime.ns) for tr in st)
    rows = []
    for ch, tr in enumerate(st, start=1):
        x = tr.data.astype(np.float64)
        fs = float(tr.stats.sampling_rate)
        hdt = round(200e-6 * fs)
        idx = np.flatnonzero(np.abs(x) >= thr)
        if idx.size == 0:
            continue
        starts = np.r_[0, np.flatnonzero(np.diff(idx) > hdt) + 1]
        ends = np.r_[starts[1:], idx.size] - 1
        on, off = idx[starts], idx[ends]
        above = np.abs(x) >= thr
        rising = np.r_[above[:1], above[1:] & ~above[:-1]]
        # per-hit reductions over [on, off]: reduceat on interleaved bounds, padded by one
        # sample so that off + 1 is always a valid index
        bounds = np.c_[on, off + 1].ravel()
        amp = np.maximum.reduceat(np.r_[np.abs(x), 0.0], bounds)[::2]
        energy = np.add.reduceat(np.r_[x * x, 0.0], bounds)[::2] / fs
        counts = np.add.reduceat(np.r_[rising, False].astype(np.int64), bounds)[::2]
        start_ns = int(tr.stats.starttime.ns)
        # onset in ns: integer sample index times the integer-ns period when exact
        onset_ns = start_ns + np.round(on * (1e9 / fs)).astype(np.int64)
        rows.append(
            pd.DataFrame(
                {
                    "file": path,
                    "channel": np.full(on.size, ch, dtype=np.int64),
                    "record": np.full(on.size, -1, dtype=np.int64),
                    "onset_ns": onset_ns,
                    "onset_s": (onset_ns - t0_ns) / 1e9,
                    "onset_sample": on.astype(np.float64),
                    "amplitude_v": amp,
                    "amplitude_db": 20 * np.log10(amp),
                    "energy_eu": energy,
                    "duration_s": (off - on) / fs,
                    "counts": counts.astype(np.int64),
                    "threshold_v": np.full(on.size, thr),
                    "picker": "threshold",
                    "pick_quality": np.ones(on.size),
                }
            )
        )
    if rows:
        hits = pd.concat(rows, ignore_index=True)
    else:
        hits = pd.DataFrame(
            {c: pd.Series(dtype=d) for c, d in (
                ("file", object), ("channel", "int64"), ("record", "int64"),
                ("onset_ns", "int64"), ("onset_s", "float64"), ("onset_sample", "float64"),
                ("amplitude_v", "float64"), ("amplitude_db", "float64"),
                ("energy_eu", "float64"), ("duration_s", "float64"), ("counts", "int64"),
                ("threshold_v", "float64"), ("picker", object), ("pick_quality", "float64"))}
        )
    return hits, t0_ns


def slow_threshold_hits(path: str, settings: Mapping[str, Any]) -> tuple[pd.DataFrame, int]:
    """:func:`threshold_hits` after sleeping ``AEKIT_TEST_TASK_DELAY`` s (default 0.2)."""
    time.sleep(float(os.environ.get("AEKIT_TEST_TASK_DELAY", "0.2")))
    return threshold_hits(path, settings)


def simple_post(
    hits: pd.DataFrame, window: float, load: Any = None
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Stand-in for ``aekit.build_events`` + ``aekit.activity`` (``post=`` of process).

    Events: hits (already in time order) closer than 100 us to the previous hit join its event.
    Activity: hit counts and summed energy in windows of ``window`` s from the run start.
    """
    ns = hits["onset_ns"].to_numpy(np.int64)
    new = np.r_[True, np.diff(ns) > 100_000] if ns.size else np.zeros(0, bool)
    eid = np.cumsum(new) - 1
    first = np.flatnonzero(new)
    energy = hits["energy_eu"].to_numpy(np.float64)
    events = pd.DataFrame(
        {
            "event_id": np.arange(first.size, dtype=np.int64),
            "onset_ns": ns[first],
            "onset_s": hits["onset_s"].to_numpy(np.float64)[first],
            "n_channels": np.bincount(eid, minlength=first.size).astype(np.int64),
            "first_channel": hits["channel"].to_numpy(np.int64)[first],
            "energy_eu": np.bincount(eid, weights=energy, minlength=first.size),
        }
    )
    t = hits["onset_s"].to_numpy(np.float64)
    n_win = int(np.floor(t.max() / window)) + 1 if t.size else 0
    w = np.floor(t / window).astype(np.int64)
    e_win = np.bincount(w, weights=energy, minlength=n_win)
    activity = pd.DataFrame(
        {
            "window_start_s": np.arange(n_win) * window,
            "window_end_s": (np.arange(n_win) + 1) * window,
            "n_hits": np.bincount(w, minlength=n_win).astype(np.int64),
            "n_events": np.bincount(w[first], minlength=n_win).astype(np.int64),
            "energy_eu": e_win,
            "cumulative_energy_eu": np.cumsum(e_win),
        }
    )
    return events, activity


def noop_task(path: str, settings: Mapping[str, Any]) -> tuple[pd.DataFrame, int]:
    """A task that does no work (one stat call): measures the engine's per-file overhead."""
    os.stat(path)
    hits = pd.DataFrame({"file": pd.Series(dtype=object),
                         "channel": pd.Series(dtype="int64"),
                         "onset_ns": pd.Series(dtype="int64"),
                         "onset_s": pd.Series(dtype="float64"),
                         "energy_eu": pd.Series(dtype="float64")})
    return hits, 0


def stand_in_simulate(params: Any, eps_max: float, *, seed: Any = None,
                      method: str | None = None) -> pd.DataFrame:
    """Stand-in for ``cdm.simulate`` in sweep tests: ~N0 H_K events, sizes ~ 1/s on 1..K.

    D(s) = 1/s on 1..K is the model's exact whole-loading size law (fixed N0, full loading),
    so summary statistics have known expectations. Raises ``cdm.NumericalError`` for K = 13,
    to test a failing run.
    """
    from cdm.errors import NumericalError

    if params.K == 13:
        raise NumericalError("K = 13: the stand-in engine refuses this value")
    rng = np.random.default_rng(seed)
    k = int(params.K)
    w = 1.0 / np.arange(1, k + 1)
    n = rng.poisson(params.N0 * w.sum())
    s = rng.choice(np.arange(1, k + 1), size=n, p=w / w.sum())
    return pd.DataFrame({"event_id": np.arange(n), "eps": np.sort(rng.uniform(0, eps_max, n)),
                         "s": s.astype(np.int64)})
