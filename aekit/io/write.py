"""Checked waveform writing: write with ObsPy, read back, compare, and refuse what would corrupt.

ObsPy writers lose data at MHz rates (signals.md): MiniSEED v2 stores record start times to 1 us,
so above 1 MHz a trace reads back split into pieces; SAC stores the sample interval as float32
(10 MHz reads back as 9999999.xx Hz) and start times to 1 ms; integer formats truncate float
samples. :func:`write` therefore writes to a temporary file, reads it back and compares every
trace (count, id, samples, sampling rate, start time to the ns) before renaming it into place;
on any difference it raises :class:`OutputError` naming the format and what would be corrupted.
"""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from obspy import Stream, Trace, UTCDateTime

from aekit.errors import OutputError, ParameterError
from aekit.tables import atomic_path

__all__ = ["compare_streams", "is_roundtrip_safe", "write"]

_NOT_WRITABLE = {"PICKLE": "pickled files execute code when read", "TRADB": (
    "write .tradb with vallenae (aekit.synth.tradb_write)")}


def _read_back(path: Path, fmt: str) -> Stream:
    import obspy

    kw: dict[str, Any] = {"round_sampling_interval": False} if fmt == "SAC" else {}
    return obspy.read(str(path), format=fmt, **kw)


def compare_streams(written: Stream, back: Stream) -> str | None:
    """First difference between two streams (None if identical to the ns and the bit).

    Compares trace count, SEED id (when the format stores one), sampling rate (to float64
    round-off, relative 1e-12), start time (integer ns), number of samples and sample values
    (as float64, exactly).
    """
    if len(written) != len(back):
        return (f"{len(written)} trace(s) read back as {len(back)} "
                "(traces split: record start times not representable)")
    for k, (a, b) in enumerate(zip(written, back, strict=True)):
        where = f"trace {k} ({a.id})"
        if a.id != b.id and b.id != "...":  # "...": the format stores no id (WAV, SEG-Y)
            return f"{where}: id read back as {b.id!r}"
        fa, fb = a.stats.sampling_rate, b.stats.sampling_rate
        # float64 round-off of 1 / (1 / fs) is fine; float32 storage (SAC: 1e-8) is not
        if not abs(fa - fb) <= 1e-12 * abs(fa):
            return (f"{where}: sampling rate {a.stats.sampling_rate!r} Hz read back as "
                    f"{b.stats.sampling_rate!r} Hz")
        if a.stats.starttime.ns != b.stats.starttime.ns:
            return (f"{where}: start time {a.stats.starttime.ns} ns read back as "
                    f"{b.stats.starttime.ns} ns")
        if a.stats.npts != b.stats.npts:
            return f"{where}: {a.stats.npts} samples read back as {b.stats.npts}"
        da = np.asarray(a.data, dtype=np.float64)
        db = np.asarray(b.data, dtype=np.float64)
        if not np.array_equal(da, db, equal_nan=True):
            diff = np.abs(da - db)
            return (f"{where}: samples changed (max abs difference {np.nanmax(diff):.3g}, "
                    f"{int(np.count_nonzero(da != db))} of {da.size})")
    return None


def write(
    stream: Stream | Trace, path: str | os.PathLike[str], format: str, **kwargs: Any
) -> Path:
    """Write ``stream`` in ObsPy ``format`` only if it reads back identical.

    Parameters
    ----------
    stream : Stream or Trace
        Data to write (ObsPy formats store the SEED id, sampling rate, start time and samples;
        ``stats.aekit`` is not stored).
    path : path-like
        Target file; written atomically (temporary name, read back, compared, renamed).
    format : str
        ObsPy format name, e.g. ``"MSEED"``, ``"SAC"``, ``"GSE2"``, ``"SLIST"``, ``"TSPAIR"``.
    **kwargs
        Passed to ObsPy's writer (e.g. ``encoding``, ``reclen`` for MSEED).

    Returns
    -------
    Path
        The written file.

    Raises
    ------
    OutputError
        The format would corrupt the data (the message says what), or writing failed.
    ParameterError
        A format aekit never writes (PICKLE, TRADB), or an empty stream.
    """
    fmt = str(format).upper()
    if fmt in _NOT_WRITABLE:
        raise ParameterError(f"format: {fmt} is not written by aekit.io.write "
                             f"({_NOT_WRITABLE[fmt]})")
    st = Stream([stream]) if isinstance(stream, Trace) else stream
    if not len(st):
        raise ParameterError("stream: no trace to write")
    if fmt == "SAC" and len(st) > 1:
        raise OutputError(f"{path}: SAC holds one trace per file, got {len(st)} traces")
    path = Path(path)
    with atomic_path(path) as tmp:
        try:
            st.write(str(tmp), format=fmt, **kwargs)
        except Exception as exc:  # each ObsPy writer raises its own types
            raise OutputError(f"{path}: ObsPy cannot write {fmt} ({type(exc).__name__}: "
                              f"{' '.join(str(exc).split())[:160]})") from exc
        try:
            back = _read_back(tmp, fmt)
        except Exception as exc:
            raise OutputError(f"{path}: {fmt} written but not readable back "
                              f"({' '.join(str(exc).split())[:160]})") from exc
        problem = compare_streams(st, back)
        if problem is not None:
            fs = sorted({tr.stats.sampling_rate for tr in st})
            raise OutputError(
                f"{path}: {fmt} would corrupt the data at {', '.join(f'{f:g}' for f in fs)} Hz: "
                f"{problem}; nothing written"
            )
    return path


@lru_cache(maxsize=256)
def _probe(fmt: str, fs: float, kind: str) -> bool:
    import tempfile

    rng = np.random.default_rng(0)
    n = 20_000
    if kind == "int":
        data = rng.integers(-2000, 2000, n).astype(np.int32)
    else:  # float64, what aekit.read returns: a float32 format (SAC) cannot hold it
        data = rng.standard_normal(n)
    tr = Trace(data=data)
    tr.stats.sampling_rate = fs
    tr.stats.starttime = UTCDateTime(ns=1_700_000_000 * 10**9)
    tr.stats.station, tr.stats.channel = "AE", "001"
    with tempfile.TemporaryDirectory() as d:
        try:
            write(tr, Path(d) / "probe", fmt)
        except (OutputError, ParameterError):
            return False
    return True


def is_roundtrip_safe(format: str, fs: float) -> bool:
    """True if ``format`` at sampling rate ``fs`` (Hz) reads back identical (probe, cached).

    The probe writes 20 000 samples twice (int32 data and float64 data, as :func:`aekit.read`
    returns; start on a whole second) with :func:`write` and compares them; True only if both
    read back identical. A True answer does not cover start times off the format's time grid
    (MiniSEED: 1 us), which :func:`write` still refuses. Measured with ObsPy 1.5.1: MSEED is
    safe up to 1 MHz and not above; SAC never holds float64 samples (float32; with float32 data
    it keeps 10 MHz exactly when read with round_sampling_interval=False, but start times only
    to the microsecond).
    """
    fmt = str(format).upper()
    if fmt in _NOT_WRITABLE:
        return False
    if not (np.isfinite(fs) and fs > 0):
        raise ParameterError(f"fs: expected a positive sampling rate in Hz, got {fs!r}")
    return _probe(fmt, float(fs), "int") and _probe(fmt, float(fs), "float")
