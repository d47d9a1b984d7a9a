"""ObsPy waveform plugin for Vallen ``.tradb`` transient databases (SQLite, decoded with vallenae).

Registered through the ``obspy.plugin.waveform`` entry points in ``pyproject.toml``, so that
``obspy.read("x.tradb")`` works once aekit is installed.

Timing (Vallen convention, checked on the vallenae steel-plate example: the ``.pridb`` hit time of
each TRAI equals its ``.tradb`` ``Time``): ``Time`` (integer ticks of ``TimeBase``) is the trigger
instant, i.e. the time of sample index ``Pretrigger``; the record's first sample is ``Pretrigger``
samples earlier. All arithmetic is on Python integers, so ``start_ns`` is exact (to the nearest ns
when 1e9 / SampleRate is not an integer). The database holds no absolute acquisition start, so the
acquisition start is 0 ns (1970-01-01) and record times are ns since acquisition start.

Samples are decoded by vallenae's blob decoder to int16 ADC counts and scaled here to float64 volts
(counts * TR_mV * 1e-3); vallenae's own float32 scaling would lose the int16 resolution of large
signals.
"""

from __future__ import annotations

import itertools
import os
import sqlite3
from pathlib import Path
from typing import Any

import numpy as np
from obspy import Stream, Trace, UTCDateTime

from aekit.errors import InputError, ParameterError
from aekit.io._stats import plain_attribdict

__all__ = ["is_tradb", "read_tradb"]

_SQLITE_MAGIC = b"SQLite format 3\x00"
_COLUMNS = ("SetID, TRAI, Time, Chan, ParamID, Pretrigger, Thr, SampleRate, Samples, DataFormat, "
            "Status")


def _as_path(filename: Any) -> Path | None:
    if isinstance(filename, (str, os.PathLike)):
        return Path(filename)
    return None


def is_tradb(filename: Any) -> bool:
    """True if ``filename`` is an SQLite database with a Vallen ``tr_data`` table.

    Cheap and never raising: ObsPy calls it on every file it auto-detects.
    """
    path = _as_path(filename)
    if path is None:
        return False
    try:
        with open(path, "rb") as fh:
            if fh.read(16) != _SQLITE_MAGIC:
                return False
        con = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True)
        try:
            row = con.execute(
                "SELECT 1 FROM sqlite_master WHERE type='table' AND name='tr_data'"
            ).fetchone()
        finally:
            con.close()
        return row is not None
    except Exception:  # any unreadable file is simply "not tradb"
        return False


def _query(path: Path, con: sqlite3.Connection, sql: str, args: tuple = ()) -> list[tuple]:
    try:
        return con.execute(sql, args).fetchall()
    except sqlite3.Error as exc:
        raise InputError(f"{path}: not a readable Vallen .tradb ({exc})") from exc


_TABLES = ("tr_globalinfo", "tr_params", "tr_data")


def _check_schema(path: Path, con: sqlite3.Connection) -> None:
    """Refuse schemas that make a SELECT run code of the file's choosing.

    A view (e.g. an endless recursive CTE named tr_globalinfo) hangs the reader, and a
    generated column (randomblob(1e9)) fills memory: found by crafting files, both refused.
    """
    kinds = dict(_query(path, con, "SELECT name, type FROM sqlite_master WHERE name IN "
                        f"({','.join('?' * len(_TABLES))})", _TABLES))
    for name in _TABLES:
        if kinds.get(name) != "table":
            what = f"is a {kinds[name]}" if name in kinds else "is missing"
            raise InputError(f"{path}: not a readable Vallen .tradb ({name} {what}, "
                             "expected a table)")
        cols = _query(path, con, f"PRAGMA table_xinfo({name})")
        if any(c[-1] in (2, 3) for c in cols):  # hidden = 2/3: generated column
            raise InputError(f"{path}: not a readable Vallen .tradb ({name} has generated "
                             "columns; refused)")


def _ns(ticks: int, per_second: int) -> int:
    """Round ticks / per_second seconds to integer nanoseconds (exact integer arithmetic)."""
    num = int(ticks) * 1_000_000_000
    return (num + per_second // 2) // per_second if num >= 0 else -((-num + per_second // 2)
                                                                    // per_second)


def read_tradb(
    filename: str | os.PathLike[str],
    headonly: bool = False,
    *,
    channel: int | list[int] | None = None,
    layout: str = "auto",
    **kwargs: Any,
) -> Stream:
    """Read a Vallen ``.tradb`` into an ObsPy Stream, one Trace per transient record (TRAI).

    Parameters
    ----------
    filename : path-like
        The ``.tradb`` file.
    headonly : bool
        Skip decoding the samples (traces have zero samples but full headers).
    channel : int or list of int, optional
        Only these Vallen channel numbers (1-based).
    layout : {"auto", "triggered", "continuous"}
        ``"triggered"``: one trace per record. ``"continuous"``: records of each channel that
        follow each other without a gap are joined into one trace. ``"auto"``: continuous if
        every channel's records are gap-free and there is more than one record per channel,
        else triggered.

    Returns
    -------
    Stream
        Samples in float64 volts; ``tr.stats.aekit`` holds file, channel, record (TRAI; -1 for
        joined continuous traces), layout, pretrigger (samples), threshold_v (V), start_ns (ns
        since acquisition start), t0_ns (0). ``tr.stats.tradb`` keeps the raw header values.

    Raises
    ------
    InputError
        Missing, empty, corrupt or truncated database, records with bad headers or blobs.
    """
    if layout not in ("auto", "triggered", "continuous"):
        raise ParameterError(f"layout: expected auto, triggered or continuous, got {layout!r}")
    path = Path(filename)
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if path.stat().st_size == 0:
        raise InputError(f"{path}: file is empty")
    if not is_tradb(path):
        raise InputError(f"{path}: not a Vallen .tradb (no SQLite tr_data table)")
    from vallenae.io.compression import decode_data_blob

    try:
        con = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True)
    except sqlite3.Error as exc:
        raise InputError(f"{path}: cannot open as SQLite ({exc})") from exc
    try:
        _check_schema(path, con)
        info = dict(_query(path, con, "SELECT Key, Value FROM tr_globalinfo"))
        try:
            timebase = int(info.get("TimeBase", 10_000_000))
        except (TypeError, ValueError):
            raise InputError(f"{path}: tr_globalinfo TimeBase is not an integer") from None
        if timebase <= 0:
            raise InputError(f"{path}: tr_globalinfo TimeBase = {timebase} is not positive")
        params = {
            int(pid): (adc, trmv)
            for pid, adc, trmv in _query(path, con, 'SELECT ID, "ADC_µV", TR_mV FROM tr_params')
        }
        sql = f"SELECT {_COLUMNS}{'' if headonly else ', Data'} FROM tr_data"
        args: tuple = ()
        if channel is not None:
            chans = [channel] if np.isscalar(channel) else list(channel)
            sql += f" WHERE Chan IN ({','.join('?' * len(chans))})"
            args = tuple(int(c) for c in chans)
        rows = _query(path, con, sql + " ORDER BY Time, Chan, SetID", args)
    finally:
        con.close()

    traces: list[Trace] = []
    for row in rows:
        setid, trai, time, chan, pid, pretrig, thr, fs, nsamp, fmt, status = row[:11]
        where = f"{path}: record TRAI {trai} (SetID {setid}, channel {chan})"
        if time is None or chan is None or fs is None or nsamp is None:
            raise InputError(f"{where}: missing Time, Chan, SampleRate or Samples")
        # corrupt headers (found by fuzzing): text, out-of-range or inconsistent fields
        try:
            time, chan, fs, nsamp, pretrig = int(time), int(chan), int(fs), int(nsamp), int(
                pretrig or 0)
        except (TypeError, ValueError, OverflowError):
            raise InputError(
                f"{where}: Time, Chan, SampleRate, Samples or Pretrigger is not an integer"
            ) from None
        if chan < 1:
            raise InputError(f"{where}: channel {chan} is not a 1-based channel number")
        if nsamp < 0 or not 0 <= pretrig <= nsamp:
            raise InputError(f"{where}: Pretrigger {pretrig} outside 0..Samples ({nsamp})")
        if abs(time) > 2**62 // max(1, 1_000_000_000 // timebase + 1):
            raise InputError(f"{where}: Time {time} ticks is out of range")
        if int(fs) <= 0:
            raise InputError(f"{where}: sampling rate {fs} Hz is not positive")
        if pid is None or int(pid) not in params:
            raise InputError(f"{where}: ParamID {pid} not in tr_params")
        adc_uv, tr_mv = params[int(pid)]
        if not headonly:
            blob = row[11]
            if blob is None:
                raise InputError(f"{where}: no sample data")
            if fmt == 0 and len(blob) % 2:
                raise InputError(f"{where}: raw sample blob has an odd number of bytes")
            try:
                counts = decode_data_blob(blob, int(fmt), float(tr_mv or 0.0), raw=True)
            except Exception as exc:  # corrupt FLAC, unknown format, ...
                raise InputError(f"{where}: cannot decode samples ({exc})") from exc
            counts = np.asarray(counts).reshape(-1)
            if counts.size != int(nsamp):
                raise InputError(
                    f"{where}: {counts.size} samples decoded, header says {nsamp} (truncated?)"
                )
            if not tr_mv or not np.isfinite(tr_mv) or tr_mv <= 0:
                raise InputError(f"{where}: tr_params TR_mV = {tr_mv} is not a positive scale")
            data = counts.astype(np.float64) * (float(tr_mv) * 1e-3)
        else:
            data = np.empty(0, dtype=np.float64)
        pretrig = int(pretrig or 0)
        trig_ns = _ns(int(time), timebase)
        start_ns = trig_ns - _ns(pretrig, int(fs))
        thr_v = (
            float(thr) * float(adc_uv) * 1e-6
            if thr is not None and adc_uv is not None and adc_uv > 0
            else float("nan")
        )
        if tr_mv and thr_v > 32768 * float(tr_mv) * 1e-3:
            raise InputError(
                f"{where}: threshold {thr_v:.4g} V above the int16 full scale "
                f"{32768 * float(tr_mv) * 1e-3:.4g} V (corrupt Thr or ADC_µV)"
            )
        tr = Trace(data=data)
        tr.stats.sampling_rate = float(fs)
        tr.stats.starttime = UTCDateTime(ns=start_ns)
        tr.stats.channel = f"{int(chan):03d}"[-3:]
        tr.stats.station = "AE"
        tr.stats.tradb = plain_attribdict(
            {"trai": int(trai) if trai is not None else -1, "setid": int(setid),
             "time_ticks": int(time), "timebase": timebase, "param_id": int(pid),
             "status": status, "data_format": int(fmt) if fmt is not None else -1,
             "tr_mv": float(tr_mv or 0.0), "adc_uv": float(adc_uv or 0.0),
             "samples": int(nsamp)}
        )
        tr.stats.aekit = plain_attribdict(
            {"file": str(path), "channel": int(chan),
             "record": int(trai) if trai is not None else -1, "layout": "triggered",
             "pretrigger": pretrig, "threshold_v": thr_v, "start_ns": int(start_ns), "t0_ns": 0,
             # int16 full scale in volts: exact saturation flag, thresholds above it refused
             "clip_v": 32767 * float(tr_mv or 0.0) * 1e-3}
        )
        traces.append(tr)
    st = Stream(traces)
    if layout != "triggered" and not headonly:
        st = _join_continuous(st, force=layout == "continuous")
    return st


def _end_ns(tr: Trace) -> int:
    """ns of the sample after the last one."""
    fs = round(tr.stats.sampling_rate)
    return tr.stats.aekit.start_ns + _ns(tr.stats.npts, fs)


def _join_continuous(st: Stream, *, force: bool) -> Stream:
    """Join gap-free consecutive records of each channel (Vallen continuous mode)."""
    by_chan: dict[int, list[Trace]] = {}
    for tr in st:
        by_chan.setdefault(tr.stats.aekit.channel, []).append(tr)
    if not by_chan:
        return st
    contiguous = {
        ch: [
            a.stats.sampling_rate == b.stats.sampling_rate and _end_ns(a) == b.stats.aekit.start_ns
            for a, b in itertools.pairwise(trs)
        ]
        for ch, trs in by_chan.items()
    }
    if not force and not all(len(v) > 0 and all(v) for v in contiguous.values()):
        return st
    out: list[Trace] = []
    for ch, trs in by_chan.items():
        groups: list[list[Trace]] = [[trs[0]]]
        for ok, tr in zip(contiguous[ch], trs[1:], strict=True):
            if ok:
                groups[-1].append(tr)
            else:
                groups.append([tr])
        for g in groups:
            first = g[0]
            data = np.concatenate([t.data for t in g])
            header = first.stats.copy()
            header.npts = len(data)  # Trace() keeps a header's npts instead of counting the data
            tr = Trace(data=data, header=header)
            tr.stats.aekit.update(
                {"record": -1, "layout": "continuous", "pretrigger": 0,
                 "records": [t.stats.aekit.record for t in g]}
            )
            out.append(tr)
    return Stream(out)
