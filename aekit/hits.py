"""Hits from an ObsPy Stream: one per triggered record, HDT/PDT/HLT detection in continuous traces.

Layouts (``tr.stats.aekit.layout``, see docs/features.md):

- ``"triggered"``: each trace is one recorder record (burst plus pretrigger). The onset is
  picked in the record (:func:`aekit.pick`), the features are measured on the first hit that
  opens in it (HDT ends it, PDT bounds the peak search). Records without a sample reaching
  the threshold give no hit.
- ``"continuous"`` (also traces without ``stats.aekit``): hits open at a threshold
  exceedance ``|v| >= thr``; a hit closes at its last exceedance when no exceedance follows
  within HDT (hit definition time; Vallen: duration discrimination time DDT); the channel is
  then blind for HLT (hit lockout time; Vallen: rearm time) counted from the moment HDT
  expired. PDT (peak definition time) bounds the peak search. The onset is picked in a window
  around the opening exceedance.

The hit chain with lockout is resolved without a loop over hits: every run of exceedances
(gaps <= HDT) points to the run holding the first exceedance after its lockout, and the runs
reached from the first one are found by pointer doubling in O(R log R).

Times: ``onset_ns = start_ns + round(onset_sample * 1e9 / fs)`` (int64 ns, absolute) and
``onset_s = (onset_ns - run_t0_ns) / 1e9``, ``run_t0_ns`` the minimum ``t0_ns`` of the stream.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from aekit.errors import InputError, ParameterError
from aekit.features import noise_window_stop, rms_v, segment_features, snr_db

__all__ = ["HIT_COLUMNS", "detect_hits", "hit_chain"]

HIT_COLUMNS = [
    "file",
    "channel",
    "record",
    "onset_ns",
    "onset_s",
    "onset_sample",
    "amplitude_v",
    "amplitude_db",
    "energy_eu",
    "signal_strength_vs",
    "duration_s",
    "rise_time_s",
    "counts",
    "rms_noise_v",
    "snr_db",
    "threshold_v",
    "picker",
    "pick_quality",
    "clipped",
]

_FALLBACK = "exceedance"  # first |v| >= thr (hardware trigger): no picker, or a failed pick


# ----------------------------------------------------------------------------- trace metadata
def _meta(tr: Any, index: int) -> dict[str, Any]:
    """The stats.aekit fields of the shared convention, with defaults for plain ObsPy traces."""
    ae = tr.stats.get("aekit", None) or {}
    start_ns = ae.get("start_ns", None)
    if start_ns is None:
        start_ns = int(tr.stats.starttime.ns)
    chan = ae.get("channel", None)
    if chan is None:
        digits = "".join(c for c in str(tr.stats.get("channel", "")) if c.isdigit())
        chan = int(digits) if digits else index + 1
    t0 = ae.get("t0_ns", None)
    return {
        "file": str(ae.get("file", "")),
        "channel": int(chan),
        "record": int(ae.get("record", -1)),
        "layout": str(ae.get("layout", "continuous")),
        "pretrigger": int(ae.get("pretrigger", 0) or 0),
        "threshold_v": float(ae.get("threshold_v", np.nan)),
        "clip_v": ae.get("clip_v", None),
        "start_ns": int(start_ns),
        "t0_ns": int(start_ns if t0 is None else t0),
    }


def _threshold(
    meta: dict[str, Any],
    x: np.ndarray,
    threshold_v: float | None,
    threshold_db: float | None,
    threshold_sigma: float,
    pretrigger: int,
) -> float:
    """Threshold in volts: argument, else dB_AE argument, else the recorder's, else k sigma."""
    if threshold_v is not None:
        thr = float(threshold_v)
    elif threshold_db is not None:
        thr = 1e-6 * 10.0 ** (float(threshold_db) / 20.0)
    elif np.isfinite(meta["threshold_v"]) and meta["threshold_v"] > 0:
        thr = meta["threshold_v"]
    else:
        thr = threshold_sigma * _noise_sigma(x, pretrigger, meta["layout"] == "triggered")
    if not (np.isfinite(thr) and thr > 0):
        raise InputError(
            f"{meta['file'] or 'trace'}: channel {meta['channel']}: no usable threshold "
            f"(got {thr!r} V; pass threshold_v or threshold_db)"
        )
    return thr


def _mad_sigma(x: np.ndarray, axis: int | None = None) -> np.ndarray:
    """Gaussian-consistent robust sigma: 1.4826 x median absolute deviation."""
    med = np.median(x, axis=axis, keepdims=True)
    return 1.4826 * np.median(np.abs(x - med), axis=axis)


def _noise_sigma(x: np.ndarray, pretrigger: int, triggered: bool) -> float:
    """Robust noise sigma (V) of a trace for the automatic threshold.

    The pretrigger when it is known; else, for a continuous trace, the whole trace (bursts are
    sparse and barely move the median); for a record without a known pretrigger the burst
    fills most samples, so the quietest 256-sample block is used (for pure noise that minimum
    is ~15 % below sigma: the threshold errs low, where a triggered record tolerates it).
    """
    if pretrigger >= 16:
        return float(_mad_sigma(x[:pretrigger]))
    if not triggered or len(x) < 1024:
        return float(_mad_sigma(x))
    bs = 256
    nb = len(x) // bs
    return float(np.min(_mad_sigma(x[: nb * bs].reshape(nb, bs), axis=1)))


# ----------------------------------------------------------------------------- picking
def _picker_name(picker: str | None) -> str:
    if picker is not None:
        return picker
    try:
        from aekit.pickers import DEFAULT_PICKER
    except ImportError:  # pickers not installed/landed: hardware-style threshold onset
        return _FALLBACK
    return str(DEFAULT_PICKER)


def _pick(
    windows: np.ndarray, fs: float, name: str, options: Mapping[str, Any]
) -> tuple[np.ndarray, np.ndarray]:
    """Onsets (samples in each row, NaN = no reliable onset) and qualities for 2-D windows."""
    n = windows.shape[0]
    if n == 0:
        return np.zeros(0), np.zeros(0)
    try:
        from aekit.pickers import pick
    except ImportError:
        raise ParameterError(f"picker: {name!r} needs aekit.pickers, which is missing") from None
    res = pick(windows, fs, method=name, **dict(options))
    onset = np.atleast_1d(np.asarray(res[0], dtype=float))
    quality = np.atleast_1d(np.asarray(res[1], dtype=float))
    return onset, quality


# ----------------------------------------------------------------------------- continuous hits
def hit_chain(pos: np.ndarray, hdt: float, lockout: float) -> tuple[np.ndarray, np.ndarray]:
    """Split sorted exceedance positions into hits with hit definition and lockout times.

    Parameters
    ----------
    pos : ndarray of int
        Sorted sample indices with ``|v| >= thr``.
    hdt : float
        Hit definition time in samples: a gap between exceedances longer than this ends a hit.
    lockout : float
        Samples from the last exceedance of a hit until the channel re-arms (HDT + HLT).

    Returns
    -------
    (first, last) : ndarray of int64
        Indices into ``pos`` of each hit's first and last exceedance.
    """
    pos = np.asarray(pos, np.int64)
    if len(pos) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    end = np.ones(len(pos), dtype=bool)
    end[:-1] = np.diff(pos) > hdt
    run_last = np.flatnonzero(end)  # last exceedance of each run
    n_runs = len(run_last)
    run_of = np.cumsum(end) - end  # run index of every exceedance
    # first exceedance at or after the re-arm time of each run; exceedances inside the lockout
    # are ignored, so the next hit may open in the middle of a later run
    nxt = np.searchsorted(pos, pos[run_last] + lockout, side="left")
    nxt_run = np.where(nxt < len(pos), run_of[np.minimum(nxt, len(pos) - 1)], n_runs)
    jump = np.append(nxt_run, n_runs)  # node n_runs: past the end, absorbing
    visited = np.zeros(n_runs + 1, dtype=bool)
    visited[0] = True
    # pointer doubling: after step k, visited holds the first 2**(k+1) runs of the chain
    for _ in range(int(np.ceil(np.log2(n_runs + 1))) + 1):
        visited[jump[np.flatnonzero(visited)]] = True
        jump = jump[jump]
        if jump[0] == n_runs:  # the chain from run 0 is shorter than the span covered
            break
    runs = np.flatnonzero(visited[:n_runs])
    first = np.empty(len(runs), np.int64)
    first[0] = 0
    # the hit in each visited run starts at the first exceedance after its predecessor's lockout
    first[1:] = nxt[runs[:-1]]
    return first, run_last[runs]


def _continuous_hits(
    x: np.ndarray,
    fs: float,
    thr: float,
    meta: dict[str, Any],
    *,
    hdt: float,
    pdt: float,
    hlt: float,
    picker: str,
    options: Mapping[str, Any],
    pick_window: int,
    noise_n: int,
    interpolate: bool,
    clip_v: float | None,
) -> dict[str, np.ndarray]:
    pos = np.flatnonzero(np.abs(x) >= thr)
    j0, j1 = hit_chain(pos, hdt, hdt + hlt)
    first, last = pos[j0], pos[j1]
    f = segment_features(
        x,
        fs,
        thr,
        first,
        last + 1,
        hdt_samples=hdt,
        pdt_samples=pdt,
        interpolate=interpolate,
        clip_v=clip_v,
    )
    n = len(first)
    onset = first.astype(float)
    quality = np.full(n, np.nan)
    used = np.full(n, _FALLBACK, dtype=object)
    half = pick_window // 2
    lo = first - half
    inside = (lo >= 0) & (lo + pick_window <= len(x))
    if picker != _FALLBACK:
        # every window holds the same number of samples: pick them as one 2-D block
        rows = lo[inside, None] + np.arange(pick_window)[None, :]
        on, q = _pick(x[rows], fs, picker, options)
        good = np.isfinite(on)
        idx = np.flatnonzero(inside)[good]
        onset[idx] = lo[idx] + on[good]
        quality[idx] = q[good]
        used[idx] = picker
    # pretrigger-like noise window: noise_n samples before the onset, after the previous hit
    prev_end = np.concatenate([[-1], last[:-1]]) + 1
    stop = np.maximum(np.floor(onset).astype(np.int64), 0)
    start = np.maximum(stop - noise_n, prev_end)
    f["rms_noise_v"] = rms_v(x, start, stop)
    f["snr_db"] = snr_db(f["amplitude_v"], f["rms_noise_v"])
    f["onset_sample"] = onset
    f["pick_quality"] = quality
    f["picker"] = used
    f["record"] = np.full(n, meta["record"], np.int64)
    return f


# ----------------------------------------------------------------------------- triggered hits
def _triggered_hits(
    traces: list[tuple[np.ndarray, dict[str, Any], float]],
    fs: float,
    *,
    hdt: float,
    pdt: float,
    picker: str,
    options: Mapping[str, Any],
    interpolate: bool,
    clip_v: float | None,
) -> dict[str, np.ndarray]:
    """All records of one sampling rate, concatenated into one flat array of segments."""
    lengths = np.array([len(t[0]) for t in traces], np.int64)
    start = np.cumsum(lengths) - lengths
    x = np.concatenate([t[0] for t in traces]) if traces else np.zeros(0)
    thr = np.array([t[2] for t in traces], float)
    clip = clip_v
    if clip is None:
        cl = [t[1]["clip_v"] for t in traces]
        clip = None if any(c is None for c in cl) else np.asarray(cl, float)
    f = segment_features(
        x,
        fs,
        thr,
        start,
        start + lengths,
        hdt_samples=hdt,
        pdt_samples=pdt,
        interpolate=interpolate,
        clip_v=clip,
    )
    has = f["first"] >= 0
    s_rel = np.where(has, f["first"] - start, -1)
    onset = s_rel.astype(float)
    quality = np.full(len(traces), np.nan)
    used = np.full(len(traces), _FALLBACK, dtype=object)
    if picker != _FALLBACK:
        # the picker takes equal-length rows: one 2-D call per distinct record length
        for n in np.unique(lengths[has]):
            rows = np.flatnonzero(has & (lengths == n))
            block = x[start[rows, None] + np.arange(n)[None, :]]
            on, q = _pick(block, fs, picker, options)
            good = np.isfinite(on)
            onset[rows[good]] = on[good]
            quality[rows[good]] = q[good]
            used[rows[good]] = picker
    pre = np.array([t[1]["pretrigger"] for t in traces], np.int64)
    stop = noise_window_stop(s_rel, lengths, pre, onset)
    f["rms_noise_v"] = rms_v(x, start, start + stop)
    f["snr_db"] = snr_db(f["amplitude_v"], f["rms_noise_v"])
    f["onset_sample"] = onset
    f["pick_quality"] = quality
    f["picker"] = used
    for key in ("file", "channel", "record", "start_ns"):
        col = [t[1][key] for t in traces]
        f[key] = np.array(col, dtype=object if key == "file" else np.int64)
    f["threshold_v"] = thr
    f["fs"] = np.full(len(traces), fs)
    return {k: v[has] for k, v in f.items()}


# ----------------------------------------------------------------------------- public
def detect_hits(
    stream: Any,
    *,
    picker: str | None = None,
    threshold_v: float | None = None,
    threshold_db: float | None = None,
    hdt_s: float = 400e-6,
    pdt_s: float | None = 200e-6,
    hlt_s: float = 1000e-6,
    run_t0_ns: int | None = None,
    threshold_sigma: float = 6.0,
    pick_window_s: float = 200e-6,
    noise_s: float = 100e-6,
    interpolate: bool = False,
    clip_v: float | None = None,
    picker_options: Mapping[str, Any] | None = None,
) -> pd.DataFrame:
    """Detect and measure hits in every trace of an ObsPy Stream.

    Parameters
    ----------
    stream : obspy.Stream
        Traces in volts with ``tr.stats.aekit`` (shared convention); traces without it are
        treated as continuous, channel from ``stats.channel`` digits, start from starttime.
    picker : str, optional
        Onset picker name (:data:`aekit.pickers.PICKERS`); default
        :data:`aekit.pickers.DEFAULT_PICKER`, or ``"exceedance"`` when the pickers are not
        installed. ``"exceedance"`` (built in): the first sample with ``|v| >= thr``, i.e. the
        hardware trigger, quality NaN. A failed pick (NaN) falls back to it on that row.
    threshold_v, threshold_db : float, optional
        Detection threshold in volts or dB_AE (re 1 uV). Default: the recorder's
        (``stats.aekit.threshold_v``), else ``threshold_sigma`` times the robust noise sigma.
    hdt_s : float
        Hit definition time in s (Vallen DDT): a gap between exceedances longer than this
        ends the hit. Applied to triggered records too.
    pdt_s : float or None
        Peak definition time in s (None: peak over the whole hit).
    hlt_s : float
        Hit lockout time in s (Vallen rearm time), continuous traces only.
    run_t0_ns : int, optional
        Origin of ``onset_s`` in ns (default: minimum ``t0_ns`` over the stream).
    threshold_sigma : float
        Multiple of the noise sigma for the automatic threshold.
    pick_window_s : float
        Window (s) centred on the opening exceedance in which continuous hits are picked.
    noise_s : float
        Length (s) of the noise window before a continuous hit's onset.
    interpolate : bool
        Band-limited interpolation of the peak amplitude (see :mod:`aekit.features`).
    clip_v : float, optional
        Recorder full scale in volts for the ``clipped`` flag (default ``stats.aekit.clip_v``
        when every trace has it, else the plateau heuristic).
    picker_options : mapping, optional
        Keyword options passed to the picker.

    Returns
    -------
    DataFrame
        The contract hit columns (:data:`HIT_COLUMNS`), sorted by onset_ns then channel;
        ``onset_sample`` is relative to the trace (record) start.
    """
    for name, val in (("hdt_s", hdt_s), ("hlt_s", hlt_s), ("pick_window_s", pick_window_s)):
        if not (val is not None and np.isfinite(val) and val > 0):
            raise ParameterError(f"{name}: must be a positive number of seconds, got {val!r}")
    if pdt_s is not None and not pdt_s > 0:
        raise ParameterError(f"pdt_s: must be > 0 s or None, got {pdt_s!r}")
    if threshold_v is not None and not threshold_v > 0:
        raise ParameterError(f"threshold_v: must be > 0 V, got {threshold_v!r}")
    if not threshold_sigma > 0:
        raise ParameterError(f"threshold_sigma: must be > 0, got {threshold_sigma!r}")
    name = _picker_name(picker)
    options = dict(picker_options or {})
    metas = [_meta(tr, i) for i, tr in enumerate(stream)]
    if run_t0_ns is None:
        run_t0_ns = min((m["t0_ns"] for m in metas), default=0)
    parts: list[pd.DataFrame] = []
    triggered: dict[float, list[tuple[np.ndarray, dict[str, Any], float]]] = {}
    for tr, meta in zip(stream, metas, strict=True):
        fs = float(tr.stats.sampling_rate)
        if not fs > 0:
            raise InputError(f"{meta['file'] or tr.id}: sampling rate {fs} Hz is not usable")
        x = np.asarray(tr.data, dtype=np.float64)
        if len(x) == 0:
            continue
        if not np.isfinite(x).all():
            bad = int(np.flatnonzero(~np.isfinite(x))[0])
            raise InputError(
                f"{meta['file'] or tr.id}: channel {meta['channel']} record {meta['record']}: "
                f"non-finite sample at index {bad}"
            )
        thr = _threshold(meta, x, threshold_v, threshold_db, threshold_sigma, meta["pretrigger"])
        full = clip_v if clip_v is not None else meta["clip_v"]
        arg = "threshold_v" if threshold_v is not None else "threshold_db"
        if full is not None and thr >= full and (threshold_v, threshold_db) != (None, None):
            # no sample can reach it: refuse instead of returning a silent empty table
            raise ParameterError(
                f"{arg}: {thr:.4g} V is at or above the full scale {full:.4g} V of "
                f"{meta['file'] or tr.id} channel {meta['channel']}"
            )
        if meta["layout"] == "triggered":
            triggered.setdefault(fs, []).append((x, meta, thr))
            continue
        if meta["layout"] != "continuous":
            raise InputError(f"{meta['file'] or tr.id}: unknown layout {meta['layout']!r}")
        f = _continuous_hits(
            x,
            fs,
            thr,
            meta,
            hdt=hdt_s * fs,
            pdt=np.inf if pdt_s is None else pdt_s * fs,
            hlt=hlt_s * fs,
            picker=name,
            options=options,
            pick_window=max(round(pick_window_s * fs), 16),
            noise_n=max(round(noise_s * fs), 8),
            interpolate=interpolate,
            clip_v=clip_v if clip_v is not None else meta["clip_v"],
        )
        n = len(f["first"])
        f["file"] = np.full(n, meta["file"], dtype=object)
        f["channel"] = np.full(n, meta["channel"], np.int64)
        f["threshold_v"] = np.full(n, thr)
        f["start_ns"] = np.full(n, meta["start_ns"], np.int64)
        f["fs"] = np.full(n, fs)
        parts.append(pd.DataFrame(f))
    for fs, traces in triggered.items():
        f = _triggered_hits(
            traces,
            fs,
            hdt=hdt_s * fs,
            pdt=np.inf if pdt_s is None else pdt_s * fs,
            picker=name,
            options=options,
            interpolate=interpolate,
            clip_v=clip_v,
        )
        parts.append(pd.DataFrame(f))
    return _assemble(parts, int(run_t0_ns))


def _assemble(parts: list[pd.DataFrame], run_t0_ns: int) -> pd.DataFrame:
    if not parts or all(len(p) == 0 for p in parts):
        return _empty()
    df = pd.concat([p for p in parts if len(p)], ignore_index=True)
    # integer ns: the float product stays exact to < 1 ns for records up to ~1e7 s
    offset = np.rint(df["onset_sample"].to_numpy() * (1e9 / df["fs"].to_numpy()))
    onset_ns = df["start_ns"].to_numpy(np.int64) + offset.astype(np.int64)
    df["onset_ns"] = onset_ns
    df["onset_s"] = (onset_ns - run_t0_ns) / 1e9
    df["counts"] = df["counts"].astype(np.int64)
    df["clipped"] = df["clipped"].astype(bool)
    df["picker"] = df["picker"].astype(str)
    df = df.sort_values(["onset_ns", "channel"], kind="stable", ignore_index=True)
    return df[HIT_COLUMNS]


def _empty() -> pd.DataFrame:
    dtypes = {
        "file": "str",
        "channel": np.int64,
        "record": np.int64,
        "onset_ns": np.int64,
        "counts": np.int64,
        "picker": "str",
        "clipped": bool,
    }
    return pd.DataFrame({c: pd.Series(dtype=dtypes.get(c, np.float64)) for c in HIT_COLUMNS})
