"""``aekit.read``: recorder files (any ObsPy waveform format, Vallen ``.tradb``) to one Stream.

Every Trace gets ``tr.stats.aekit`` (file, channel, record, layout, pretrigger, threshold_v,
start_ns, t0_ns; see docs/reading.md) and is checked: zero-length traces, NaN/inf samples,
non-positive sampling rates and mixed sampling rates in one file raise :class:`InputError` naming
the file (or are dropped with a warning with ``errors="skip"``).

Format detection is done here, not by ``obspy.read``: ObsPy's auto-detection includes the PICKLE
format, and unpickling an untrusted file executes code. PICKLE is never read.
"""

from __future__ import annotations

import functools
import itertools
import os
import re
import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
from obspy import Stream, Trace

from aekit.errors import InputError, ParameterError
from aekit.io._stats import plain_attribdict

__all__ = ["RECORDER_EXTENSIONS", "detect_format", "expand_paths", "read"]

# extensions a directory is expanded to (case-insensitive); explicit file paths may have any name
RECORDER_EXTENSIONS = frozenset(
    {".tradb", ".mseed", ".miniseed", ".ms", ".sac", ".seg2", ".sg2", ".wav", ".gse", ".gse2",
     ".ascii", ".tspair", ".slist", ".segy", ".sgy", ".su"}
)
_REFUSED = frozenset({"PICKLE"})  # executing untrusted content
# ObsPy's C GSE decoder crashes the interpreter (segmentation fault) on corrupt CM6 data, found
# by tests/test_io_fuzz.py: these formats are decoded in a forked child process
_ISOLATED = frozenset({"GSE2", "GSE1"})
ISOLATED_TIMEOUT_S = 120.0
_LAYOUTS = ("triggered", "continuous")


class ReadWarning(UserWarning):
    """A trace was dropped (``errors="skip"``) or a file needed a workaround."""


def expand_paths(paths: str | os.PathLike[str] | Iterable[str | os.PathLike[str]]) -> list[Path]:
    """Expand files and directories (recursively, by :data:`RECORDER_EXTENSIONS`) to files.

    Raises
    ------
    InputError
        A path does not exist, or a directory holds no recorder file.
    """
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    out: list[Path] = []
    for p in paths:
        p = Path(p)
        if p.is_dir():
            found = sorted(
                f for f in p.rglob("*")
                if f.is_file() and f.suffix.lower() in RECORDER_EXTENSIONS
                and not any(part.startswith(".") for part in f.relative_to(p).parts)
            )
            if not found:
                raise InputError(
                    f"{p}: directory holds no recorder file "
                    f"({', '.join(sorted(RECORDER_EXTENSIONS))})"
                )
            out.extend(found)
        elif p.exists():
            out.append(p)
        else:
            raise InputError(f"{p}: no such file or directory")
    if not out:
        raise InputError("no input files given")
    return out


@functools.lru_cache(maxsize=1)
def _format_checks() -> tuple[tuple[str, Any], ...]:
    """(name, isFormat) of every ObsPy waveform plugin but PICKLE and TRADB, in ObsPy's order.

    Looked up once per process: resolving an entry point's distribution name parses its
    package metadata on every call (0.17 ms per MiniSEED file, measured; more for formats
    that come later in ObsPy's list).
    """
    from obspy.core.util.base import ENTRY_POINTS
    from obspy.core.util.misc import buffered_load_entry_point

    checks = []
    for name, ep in ENTRY_POINTS["waveform"].items():
        if name in _REFUSED or name == "TRADB":
            continue
        try:
            is_format = buffered_load_entry_point(
                ep.dist.name, f"obspy.plugin.waveform.{name}", "isFormat"
            )
        except Exception:  # a broken plugin must not stop detection by the others
            continue
        checks.append((name, is_format))
    return tuple(checks)


# obspy.read's own keywords (it trims, calibrates or decompresses after the format's reader):
# with any of them the read goes through obspy.read, without them straight to the reader
# (its dtype is aekit.read's own argument)
_OBSPY_READ_KEYWORDS = frozenset(
    {"starttime", "endtime", "nearest_sample", "apply_calib", "check_compression"}
)


@functools.cache
def _plugin_reader(name: str) -> Any:
    """The ``readFormat`` function of ObsPy's waveform plugin ``name``, looked up once.

    ``obspy.read(path, format=name)`` spends ~1.4 ms per MiniSEED file (28 % of the read,
    measured on the benchmark files of benchmarks/bench_process.py) around this function:
    the ``glob`` of the path, the archive probes of its decompression decorator (which open
    the file twice more), and the entry point's package metadata, parsed again on every call.
    aekit detects the format itself and never reads archives (a compressed file is an
    unknown format), so it calls the reader directly, as obspy.read's ``_read`` does, with
    the same arguments.
    """
    from obspy.core.util.base import ENTRY_POINTS
    from obspy.core.util.misc import buffered_load_entry_point

    ep = ENTRY_POINTS["waveform"][name]
    return buffered_load_entry_point(ep.dist.name, f"obspy.plugin.waveform.{name}", "readFormat")


def _obspy_read(path: Path, name: str, kw: dict[str, Any]) -> Stream:
    """``obspy.read(str(path), format=name, **kw)``, calling the plugin directly when it can."""
    if _OBSPY_READ_KEYWORDS.isdisjoint(kw):
        try:
            reader = _plugin_reader(name)
        except (KeyError, ImportError):  # not a waveform plugin: obspy.read says so
            reader = None
        if reader is not None:
            # obspy.read's defaults, passed on to every reader as it does
            st = reader(str(path), starttime=None, endtime=None, nearest_sample=True,
                        format=name, **{"headonly": False, **kw})
            for tr in st:
                tr.stats._format = name
            return st
    import obspy

    return obspy.read(str(path), format=name, **kw)


def detect_format(path: str | os.PathLike[str]) -> str:
    """Name of the ObsPy waveform format of ``path`` (``TRADB`` included, PICKLE never).

    Raises
    ------
    InputError
        No reader recognises the file.
    """
    from aekit.io.tradb import is_tradb

    path = Path(path)
    if is_tradb(path):
        return "TRADB"
    for name, is_format in _format_checks():
        try:
            if is_format(str(path)):
                return name
        except Exception:  # a broken isFormat of one plugin must not stop detection
            continue
    raise InputError(f"{path}: unknown format (not a waveform file ObsPy or aekit can read)")


def _read_one(path: Path, fmt: str | None, kwargs: dict[str, Any]) -> tuple[Stream, str]:
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if path.is_dir():
        raise InputError(f"{path}: is a directory")
    if path.stat().st_size == 0:
        raise InputError(f"{path}: file is empty")
    name = fmt.upper() if fmt else detect_format(path)
    if name in _REFUSED:
        raise ParameterError(f"format: {name} is refused (reading it would execute file content)")
    kw = dict(kwargs)
    if name == "SAC":
        # ObsPy rounds the float32 SAC interval to microseconds: 10 MHz reads back as 0 Hz
        kw.setdefault("round_sampling_interval", False)
    try:
        if name in _ISOLATED:
            return _read_isolated(path, name, kw), name
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # readers warn on corrupt records; we check below
            st = _obspy_read(path, name, kw)
    except InputError:
        raise
    except (Exception, MemoryError) as exc:  # every reader has its own exception types
        text = str(exc).strip().splitlines()
        short = text[0][:160] if text else type(exc).__name__
        raise InputError(f"{path}: cannot read as {name} ({type(exc).__name__}: {short})") from exc
    if not kw.get("headonly"):
        _check_complete(st, path, name)
    return st, name


def _check_complete(st: Stream, path: Path, name: str) -> None:
    """Refuse a truncated file that the reader accepted silently (found by fuzzing).

    ObsPy's ASCII and WAV readers keep the header's sample count in ``stats.npts`` but return
    the shorter data; libmseed drops a cut final record without an error.
    """
    for tr in st:
        if tr.stats.npts != len(tr.data):
            raise InputError(
                f"{path}: trace {tr.id}: header says {tr.stats.npts} samples, file holds "
                f"{len(tr.data)} (truncated?)"
            )
    if name == "MSEED":
        from obspy.io.mseed.util import get_record_information

        # fast path: the decoded records of one length account for every byte of the file,
        # so nothing follows the last complete record (the check below would find 0 excess
        # bytes; it re-opens the file and parses the first record header)
        heads = [tr.stats.get("mseed") or {} for tr in st]
        lengths = {int(h.get("record_length", 0)) for h in heads}
        nrec = [h.get("number_of_records") for h in heads]
        if len(st) and len(lengths) == 1 and None not in nrec:
            used = sum(int(k) for k in nrec) * lengths.pop()
            if used == path.stat().st_size:
                return
        try:
            excess = int(get_record_information(str(path)).get("excess_bytes", 0))
        except Exception:  # unreadable first record: the reader succeeded, keep its result
            excess = 0
        if excess:
            raise InputError(
                f"{path}: {excess} bytes after the last complete MiniSEED record (truncated?)"
            )


def _child_read(path: str, name: str, kw: dict[str, Any], conn: Any) -> None:
    """In the child: read, then send plain headers (JSON) and samples (.npy, no pickle)."""
    import faulthandler
    import io
    import json

    import obspy

    # a crash here is expected on corrupt files and reported by the parent: no stack dump
    faulthandler.disable()

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            st = obspy.read(path, format=name, **kw)
        heads = [{"network": tr.stats.network, "station": tr.stats.station,
                  "location": tr.stats.location, "channel": tr.stats.channel,
                  "sampling_rate": float(tr.stats.sampling_rate),
                  "start_ns": int(tr.stats.starttime.ns)} for tr in st]
        conn.send_bytes(json.dumps({"ok": heads}).encode())
        for tr in st:
            buf = io.BytesIO()
            np.save(buf, np.asarray(tr.data), allow_pickle=False)
            conn.send_bytes(buf.getvalue())
    except Exception as exc:
        text = str(exc).strip().splitlines()
        short = text[0][:160] if text else ""
        conn.send_bytes(json.dumps({"err": f"{type(exc).__name__}: {short}"}).encode())
    finally:
        conn.close()


def _read_isolated(path: Path, name: str, kw: dict[str, Any]) -> Stream:
    """Read with ObsPy in a forked child so that a crashing C decoder cannot kill us.

    Only JSON headers and .npy samples (``allow_pickle=False``) come back: nothing from the
    child is unpickled.
    """
    import io
    import json
    import multiprocessing as mp

    from obspy import UTCDateTime

    try:
        ctx = mp.get_context("fork")
        recv, send = ctx.Pipe(duplex=False)
        proc = ctx.Process(target=_child_read, args=(str(path), name, kw, send), daemon=True)
        proc.start()
    except (ValueError, AssertionError, OSError):
        # no fork here (another platform, or a daemonic worker such as dask's, which may not
        # have children): read in-process, without the crash protection
        import obspy

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return obspy.read(str(path), format=name, **kw)
    send.close()
    try:
        if not recv.poll(ISOLATED_TIMEOUT_S):
            raise InputError(f"{path}: {name} reader took more than {ISOLATED_TIMEOUT_S:g} s")
        try:
            msg = json.loads(recv.recv_bytes())
            traces = []
            for h in msg.get("ok", []):
                data = np.load(io.BytesIO(recv.recv_bytes()), allow_pickle=False)
                tr = Trace(data=data)
                tr.stats.network, tr.stats.station = h["network"], h["station"]
                tr.stats.location, tr.stats.channel = h["location"], h["channel"]
                tr.stats.sampling_rate = h["sampling_rate"]
                tr.stats.starttime = UTCDateTime(ns=h["start_ns"])
                traces.append(tr)
        except (EOFError, OSError, ValueError):
            proc.join(5)
            raise InputError(
                f"{path}: the {name} decoder crashed on this file (exit code {proc.exitcode}); "
                "corrupt data?"
            ) from None
        if "err" in msg:
            raise InputError(f"{path}: cannot read as {name} ({msg['err']})")
        return Stream(traces)
    finally:
        recv.close()
        if proc.is_alive():
            proc.kill()
        proc.join(5)


def _channel_numbers(st: Stream) -> list[int]:
    """1-based channel number per trace: digits of the channel code when distinct, else order."""
    ids = [tr.id for tr in st]
    uniq = list(dict.fromkeys(ids))
    nums: dict[str, int] = {}
    for tr in st:
        seg2 = getattr(tr.stats, "seg2", None)
        code = str(seg2.get("CHANNEL_NUMBER", "")) if seg2 else ""
        m = re.search(r"(\d+)$", code or tr.stats.channel or tr.stats.location or "")
        if m:
            nums.setdefault(tr.id, int(m.group(1)))
    if len(nums) == len(uniq) and len(set(nums.values())) == len(uniq) and min(nums.values()) > 0:
        return [nums[i] for i in ids]
    order = {tid: k + 1 for k, tid in enumerate(sorted(uniq))}
    return [order[i] for i in ids]


def _annotate(st: Stream, path: Path, layout: str | None, pretrigger: int | None) -> None:
    """Fill ``stats.aekit`` of ObsPy-format traces (tradb traces carry it already)."""
    if layout not in (None, *_LAYOUTS):
        raise ParameterError(f"layout: expected triggered or continuous, got {layout!r}")
    lay = layout or "continuous"
    chans = _channel_numbers(st)
    starts = [tr.stats.starttime.ns for tr in st]
    t0 = min(starts) if starts else 0
    order = np.argsort(np.asarray(starts, dtype=np.int64), kind="stable")
    rec = np.empty(len(st), dtype=np.int64)
    rec[order] = np.arange(1, len(st) + 1)
    for k, tr in enumerate(st):
        tr.stats.aekit = plain_attribdict(
            {"file": str(path), "channel": int(chans[k]),
             "record": int(rec[k]) if lay == "triggered" else -1, "layout": lay,
             "pretrigger": int(pretrigger or 0) if lay == "triggered" else 0,
             "threshold_v": float("nan"), "start_ns": int(starts[k]), "t0_ns": int(t0)}
        )


def _problem(tr: Trace) -> str | None:
    """What makes a trace unusable (None if nothing)."""
    fs = tr.stats.sampling_rate
    if not np.isfinite(fs) or fs <= 0:
        return f"sampling rate {fs} Hz is not positive"
    if tr.stats.npts == 0:
        return "zero-length trace"
    data = tr.data
    if data.dtype.kind in "fc":
        bad = ~np.isfinite(data)
        if bad.any():
            return (f"{int(bad.sum())} NaN/inf samples of {data.size} "
                    f"(first at sample {int(np.argmax(bad))})")
    return None


def _where(tr: Trace) -> str:
    a = tr.stats.aekit
    rec = f" record {a.record}" if a.record >= 0 else ""
    return f"{a.file}: channel {a.channel}{rec}"


def _warn_overlaps(traces: list[Trace]) -> None:
    """Warn when continuous traces of one channel overlap in time (gaps are normal: kept apart)."""
    spans: dict[int, list[tuple[int, int]]] = {}
    for tr in traces:
        a = tr.stats.aekit
        if a.layout != "continuous":
            continue
        end = a.start_ns + round(tr.stats.npts * 1e9 / tr.stats.sampling_rate)
        spans.setdefault(a.channel, []).append((a.start_ns, end))
    for ch, sp in spans.items():
        sp.sort()
        for (_, e0), (s1, _) in itertools.pairwise(sp):
            if s1 < e0:
                warnings.warn(
                    f"{traces[0].stats.aekit.file}: channel {ch}: traces overlap by "
                    f"{(e0 - s1) / 1e3:g} us at {s1} ns (duplicated data?)", ReadWarning,
                    stacklevel=4)
                break


def _check(st: Stream, path: Path, errors: str, allow_mixed_rates: bool) -> Stream:
    keep: list[Trace] = []
    for tr in st:
        msg = _problem(tr)
        if msg is None:
            keep.append(tr)
        elif errors == "raise":
            raise InputError(f"{_where(tr)}: {msg}")
        else:
            warnings.warn(f"{_where(tr)}: {msg}; trace dropped", ReadWarning, stacklevel=3)
    if not keep:
        raise InputError(f"{path}: no usable trace")
    _warn_overlaps(keep)
    rates = sorted({tr.stats.sampling_rate for tr in keep})
    if len(rates) > 1 and not allow_mixed_rates:
        raise InputError(
            f"{path}: mixed sampling rates {', '.join(f'{r:g}' for r in rates)} Hz in one file "
            "(pass allow_mixed_rates=True to accept)"
        )
    return Stream(keep)


def read(
    paths: str | os.PathLike[str] | Iterable[str | os.PathLike[str]],
    format: str | None = None,
    *,
    layout: str | None = None,
    pretrigger: int | None = None,
    errors: str = "raise",
    allow_mixed_rates: bool = False,
    headonly: bool = False,
    dtype: Any = np.float64,
    **kwargs: Any,
) -> Stream:
    """Read recorder files into one Stream with ``tr.stats.aekit`` on every Trace.

    Parameters
    ----------
    paths : path-like or iterable of path-like
        Files or directories (expanded recursively to files with a recorder extension, see
        :data:`RECORDER_EXTENSIONS`).
    format : str, optional
        ObsPy format name (``"MSEED"``, ``"SAC"``, ``"SEG2"``, ``"TRADB"``, ...); detected per
        file when omitted. ``"PICKLE"`` is refused.
    layout : {"triggered", "continuous"}, optional
        For ObsPy formats: ``"continuous"`` (default) treats traces as continuous streams
        (record -1); ``"triggered"`` treats each trace as one record (record = 1-based index in
        start-time order, pretrigger from ``pretrigger``). For ``.tradb`` the default is the
        file's own layout (records, joined when gap-free); ``"triggered"`` / ``"continuous"``
        force it.
    pretrigger : int, optional
        Pretrigger length in samples for triggered ObsPy-format traces (0 when unknown).
    errors : {"raise", "skip"}
        A bad trace (zero length, NaN/inf samples, bad sampling rate) raises, or is dropped
        with a :class:`ReadWarning`.
    allow_mixed_rates : bool
        Accept different sampling rates within one file.
    headonly : bool
        Read headers only (no samples, no sample checks).
    dtype : numpy dtype or None
        Sample type of every trace (default float64: integer counts cannot overflow in
        arithmetic such as x**2). None keeps the reader's own: int32 counts for MiniSEED
        STEIM, float32 for SAC, float64 volts for ``.tradb``; that saves a conversion and
        up to half the memory, and :func:`aekit.detect_hits` measures integer counts as they
        are (``aekit process`` reads so).
    **kwargs
        Passed to the format's reader.

    Returns
    -------
    Stream
        Traces of all files in input order. Samples: volts for ``.tradb``; ObsPy formats
        keep their units (counts for MiniSEED); as ``dtype``. Times: ``stats.aekit.start_ns``
        (int ns).

    Raises
    ------
    InputError
        Missing, empty, truncated, corrupt or unknown-format file, or a bad trace.
    ParameterError
        Bad ``layout``, ``errors`` or refused ``format``.
    """
    if errors not in ("raise", "skip"):
        raise ParameterError(f"errors: expected 'raise' or 'skip', got {errors!r}")
    if dtype is not None:
        try:
            dtype = np.dtype(dtype)
        except TypeError:
            raise ParameterError(f"dtype: not a numpy dtype: {dtype!r}") from None
        if dtype.kind not in "iuf":
            raise ParameterError(f"dtype: expected an integer or float type, got {dtype}")
    if layout not in (None, *_LAYOUTS):
        raise ParameterError(f"layout: expected triggered or continuous, got {layout!r}")
    if pretrigger is not None and (int(pretrigger) != pretrigger or pretrigger < 0):
        raise ParameterError(f"pretrigger: expected a non-negative integer, got {pretrigger!r}")
    out = Stream()
    for path in expand_paths(paths):
        kw = dict(kwargs)
        if headonly:
            kw["headonly"] = True
        fmt = format.upper() if format else None
        if fmt == "TRADB" or (fmt is None and path.suffix.lower() == ".tradb"):
            from aekit.io.tradb import read_tradb

            st = read_tradb(path, layout=layout or "auto", **kw)
        else:
            st, name = _read_one(path, fmt, kw)
            if name != "TRADB":
                _annotate(st, path, layout, pretrigger)
            elif layout is not None:
                from aekit.io.tradb import read_tradb

                st = read_tradb(path, layout=layout, **kw)
        if not len(st):
            raise InputError(f"{path}: file holds no trace")
        if not headonly:  # before any dtype conversion: integer samples cannot be NaN
            st = _check(st, path, errors, allow_mixed_rates)
        if dtype is not None:
            for tr in st:
                if tr.data.dtype != dtype:
                    tr.data = tr.data.astype(dtype)
        out.extend(st.traces)
    return out
