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

import functools
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd
from obspy.core import AttribDict

from aekit.errors import AekitError, InputError, ParameterError
from aekit.features import (
    _CHUNK,
    RECORD_BLOCK,
    HitSpans,
    RecordWork,
    _ranges,
    _seg_sum,
    amplitude_db,
    clipped,
    counts,
    duration_s,
    energy_eu,
    interpolated_peak,
    merge_record_features,
    noise_window_stop,
    peak,
    record_features,
    record_noise_rms,
    rise_time_s,
    rms_v,
    segment_features,
    signal_strength_vs,
    snr_db,
    sparse_record_features,
)

__all__ = ["HIT_COLUMNS", "THRESHOLD_SAMPLE", "detect_hits", "hit_chain", "spread_sample"]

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
# a good value of detect_hits(threshold_sample=...): the MAD of 16384 samples spread over a
# continuous trace in runs of 8 is 0.8 % rms from the whole-trace MAD on white noise, 1.7 %
# on noise band-limited to 100-300 kHz at 10 MHz, but on coarse integer ADC data (noise of
# ~10 counts) it can land one MAD level (1/8 = 12 %) away; not the default (docs/features.md)
THRESHOLD_SAMPLE = 16384
# equal-length records go through the dense block path (False: the flat segment path, which
# the tests use as the reference)
_DENSE_RECORDS = True


# ----------------------------------------------------------------------------- trace metadata
def _meta(tr: Any, index: int) -> dict[str, Any]:
    """The stats.aekit fields of the shared convention, with defaults for plain ObsPy traces."""
    ae = tr.stats.get("aekit", None) or {}
    if isinstance(ae, AttribDict):
        # an AttribDict keeps its items in __dict__: plain dict look-ups, ~3x faster than
        # its Mapping get (this runs once per record: 8000 times per triggered file)
        ae = ae.__dict__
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
    sample: int | None = None,
    abs_x: np.ndarray | None = None,
) -> float:
    """Threshold in volts: argument, else dB_AE argument, else the recorder's, else k sigma."""
    if threshold_v is not None:
        thr = float(threshold_v)
    elif threshold_db is not None:
        thr = 1e-6 * 10.0 ** (float(threshold_db) / 20.0)
    elif math.isfinite(meta["threshold_v"]) and meta["threshold_v"] > 0:
        thr = meta["threshold_v"]
    else:
        thr = threshold_sigma * _noise_sigma(
            x, pretrigger, meta["layout"] == "triggered", sample, abs_x
        )
    if not (math.isfinite(thr) and thr > 0):
        raise InputError(
            f"{meta['file'] or 'trace'}: channel {meta['channel']}: no usable threshold "
            f"(got {thr!r} V; pass threshold_v or threshold_db)"
        )
    return thr


def _mad_sigma(
    x: np.ndarray, axis: int | None = None, *, abs_x: np.ndarray | None = None
) -> np.ndarray:
    """Gaussian-consistent robust sigma: 1.4826 x median absolute deviation.

    ``abs_x`` (1-D only): ``|x|`` already computed by the caller; when the median is exactly
    0 (zero-offset ADC counts) the deviations are ``|x|`` and two passes are saved. It is
    never modified.
    """
    if axis is None:
        med = _median_of_ties(x)
        if med is None:
            d = _abs_dev(x)
        elif med == 0.0 and abs_x is not None:
            d = abs_x  # |x - 0| (x - 0 is x exactly, also for -0.0: |.| makes it +0.0)
            mad = _median_of_ties(d)
            return 1.4826 * (_median_inplace(d.copy()) if mad is None else mad)
        else:
            d = np.subtract(x, med)
            np.abs(d, out=d)
        mad = _median_of_ties(d)
        return 1.4826 * (_median_inplace(d) if mad is None else mad)
    med = np.median(x, axis=axis, keepdims=True)
    return 1.4826 * np.median(np.abs(x - med), axis=axis)


def _median_inplace(p: np.ndarray) -> float:
    """``np.median`` of a finite 1-D float64 array, reordering ``p`` in place.

    One single-kth partition (np.median partitions for the two middle ranks plus a NaN
    check: ~5x slower on 1e5 samples); the lower middle of an even count is the maximum
    of the left part. Same value as np.median bit for bit: (a + b) / 2 is its mean of two.
    """
    n = len(p)
    k = n // 2
    p.partition(k)
    hi = float(p[k])
    if n % 2:
        return hi
    return (float(p[:k].max()) + hi) / 2.0


def _median_of_ties(x: np.ndarray, tries: int = 3) -> float | None:
    """Exact median of a finite 1-D array when it sits in a block of tied values, else None.

    Integer-valued recorder data (ADC counts) tie heavily: the median of ~2048 spread samples
    is then usually the median, and two counting passes prove it (the middle rank(s) lie in
    [count(x < g), count(x <= g))), about 3x cheaper than a partition. When the counts show
    the median below (above) the guess, the next smaller (larger) value of the subsample is
    tried, up to ``tries`` values (for noise of ~10 counts the first guess of the median of
    |x| misses in ~1 trace of 4; a retry costs 2 passes, a partition ~25). Untied data fail
    the cheap test on the subsample and go to the partition. The guesses only decide which
    values the counts test, never the result.
    """
    n = len(x)
    if n < 1024:
        return None
    sub = x[:: max(n // 2048, 1)]
    mid = len(sub) // 2
    sub = np.partition(sub, mid)
    # compared as x's own type: integer counts against a float would be cast sample by
    # sample (2.5x slower, measured on 1e5 int32 samples)
    gv = sub[mid]
    if np.count_nonzero(sub == gv) < 4 or not np.isfinite(float(gv) * 2):
        return None
    k = n // 2
    lo = k - 1 if n % 2 == 0 else k
    for _ in range(tries):
        below = np.count_nonzero(x < gv)
        if below > lo:  # the middle rank(s) lie below gv
            cand = sub[:mid][sub[:mid] < gv]
            if not cand.size:
                return None
            gv = cand.max()
            continue
        if k >= below + np.count_nonzero(x == gv):  # above gv (or straddling it)
            cand = sub[mid + 1 :][sub[mid + 1 :] > gv]
            if not cand.size:
                return None
            gv = cand.min()
            continue
        g = float(gv)
        return (g + g) / 2.0  # np.median's mean of the two middle values (both g)
    return None


def _abs_dev(x: np.ndarray) -> np.ndarray:
    """``|x - median(x)|`` as a new array (x untouched), one partition and no extra copy."""
    p = np.array(x, dtype=np.float64, copy=True)
    med = _median_inplace(p)
    # the median is order-free: the deviations of the reordered copy have the same median
    np.subtract(p, med, out=p)
    return np.abs(p, out=p)


def spread_sample(x: np.ndarray, size: int) -> np.ndarray:
    """About ``size`` samples of ``x`` spread evenly over it, in runs of 8 consecutive ones.

    Runs of 8 float64 samples are 64-byte cache lines: the copy reads ~size/len(x) of the
    trace's memory (a plain stride under 8 samples would read every line). Returns ``x``
    itself when it is shorter than 2 x size.
    """
    n = len(x)
    if n < 2 * size:
        return x
    rows = x[: n - n % 8].reshape(-1, 8)
    step = rows.shape[0] // (size // 8)
    return rows[::step][: size // 8].ravel()


def _noise_sigma(
    x: np.ndarray, pretrigger: int, triggered: bool, sample: int | None = None,
    abs_x: np.ndarray | None = None,
) -> float:
    """Robust noise sigma (V) of a trace for the automatic threshold.

    The pretrigger when it is known; else, for a continuous trace, the whole trace (bursts are
    sparse and barely move the median) or, with ``sample``, :func:`spread_sample` of it
    (error bound in docs/features.md); for a record without a known pretrigger the burst
    fills most samples, so the quietest 256-sample block is used (for pure noise that minimum
    is ~15 % below sigma: the threshold errs low, where a triggered record tolerates it).
    """
    if pretrigger >= 16:
        return float(_mad_sigma(x[:pretrigger]))
    if not triggered or len(x) < 1024:
        if sample is not None and not triggered and len(x) >= 2 * sample:
            return float(_mad_sigma(spread_sample(x, sample)))
        return float(_mad_sigma(x, abs_x=abs_x))
    bs = 256
    nb = len(x) // bs
    return float(np.min(_mad_sigma(x[: nb * bs].reshape(nb, bs), axis=1)))


class _NonFinite(AekitError):
    """A block of records holds a NaN/inf sample (detect_hits then names the first one)."""


def _finite(x: np.ndarray) -> bool:
    """Whether every sample is finite: a finite sum proves it (NaN and inf propagate)."""
    with np.errstate(over="ignore", invalid="ignore"):
        return bool(np.isfinite(np.add.reduce(x))) or bool(np.isfinite(x).all())


def _nonfinite_error(x: np.ndarray, meta: dict[str, Any], tr: Any) -> InputError:
    bad = int(np.flatnonzero(~np.isfinite(x))[0])
    return InputError(
        f"{meta['file'] or tr.id}: channel {meta['channel']} record {meta['record']}: "
        f"non-finite sample at index {bad}"
    )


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
def _gather(x: np.ndarray, idx: np.ndarray, out: np.ndarray) -> None:
    """``out[:] = x[idx]`` as float64 (x: float64, or integer counts of a continuous trace)."""
    if x.dtype == out.dtype:
        np.take(x, idx, out=out)
    else:  # exact: integer counts of up to 32 bits are float64 values
        out[:] = x[idx]


def _native_counts(x: np.ndarray) -> bool:
    """Whether a continuous trace is measured on its integer counts (no float64 copy).

    Up to 32 bits, where every count is a float64 value (int64 counts above 2**53 round, so
    they go through the float64 copy and keep its results).
    """
    return x.dtype.kind in "iu" and x.dtype.itemsize <= 4


def _abs_into(x: np.ndarray, buf: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``|x|`` exactly, into a reused buffer of x's dtype (grown when short): (|x|, buffer).

    Signed integers: ``np.abs`` wraps the most negative value (|-2**31| is -2**31 in int32),
    whose bits read as the unsigned type are the right magnitude, so the unsigned view of
    the result is exact for every value. Unsigned integers are their own magnitude.
    """
    if x.dtype.kind == "u":
        return x, buf
    if buf.dtype != x.dtype or len(buf) < len(x):
        buf = np.empty(len(x), dtype=x.dtype)
    a = np.abs(x, out=buf[: len(x)])
    if x.dtype.kind == "i":
        a = a.view(np.dtype(f"u{x.dtype.itemsize}"))
    return a, buf


def _at_least(a: np.ndarray, thr: float) -> np.ndarray:
    """``a >= thr`` (a: magnitudes, float or unsigned integer; thr > 0).

    For integers it is ``a >= ceil(thr)`` in a's own type, the same samples without the
    per-sample cast of an integer-to-float comparison (~2.8x faster on 1e5 samples).
    """
    if a.dtype.kind != "u":
        return a >= thr
    t = math.ceil(thr)
    if t > np.iinfo(a.dtype).max:
        return np.zeros(len(a), dtype=bool)
    return a >= a.dtype.type(t)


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


def _continuous_batch(
    items: list[tuple[np.ndarray, dict[str, Any], float, float | None, np.ndarray]],
    fs: float,
    *,
    hdt: float,
    pdt: float,
    hlt: float,
    picker: str,
    options: Mapping[str, Any],
    pick_window: int,
    noise_n: int,
    interpolate: bool,
) -> dict[str, np.ndarray]:
    """Hits of several continuous traces of one sampling rate, measured in one pass.

    ``items``: (samples, metadata, threshold, full scale, exceedance positions) per trace. One
    hit chain runs for all traces (laid on one axis, gap-separated); per trace only one gather
    each of the hit, pick-window and noise samples into compact arrays (a loop over traces, not
    hits), so the features take one call and the picker one 2-D call for all traces. Every
    per-hit reduction sees the same samples in the same order as one call per trace, so the
    result is identical to it (tests/test_hits_speed_equivalence.py); the peak key is computed
    per block of the trace as :func:`aekit.features.segment_features` would split it
    (``group=``; see :func:`aekit.features.peak`).
    """
    half = pick_window // 2
    n_t = len(items)
    lens = np.array([len(it[0]) for it in items], np.int64)
    # all traces on one axis, each shifted by a gap longer than any trace plus HDT and the
    # lockout: one hit chain for all of them, identical to one per trace (a run of
    # exceedances or a lockout never reaches across the gap)
    gap = int(lens.max()) + int(np.ceil(hdt)) + int(np.ceil(hdt + hlt)) + 2
    base = np.arange(n_t, dtype=np.int64) * gap
    n_pos = np.array([len(it[4]) for it in items], np.int64)
    pos = np.concatenate([it[4] for it in items]).astype(np.int64) + np.repeat(base, n_pos)
    j0, j1 = hit_chain(pos, hdt, hdt + hlt)
    first_g, last_g = pos[j0], pos[j1]
    tr = first_g // gap
    first, last = first_g - base[tr], last_g - base[tr]
    nh = len(first)
    n = last - first + 1
    fc = np.cumsum(n) - n  # hit samples in a compact array, hit after hit, trace after trace
    lc = fc + n - 1
    counts_h = j1 - j0 + 1
    h = np.repeat(np.arange(nh), counts_h)
    ex = pos[_ranges(j0, j1 + 1)] - first_g[h] + fc[h]
    hb = np.searchsorted(tr, np.arange(n_t + 1))  # hits of trace t: hb[t] .. hb[t + 1]
    sb = np.append(fc, int(n.sum()))[hb]  # their compact samples: sb[t] .. sb[t + 1]
    idx = _ranges(first, last + 1)  # sample index in its trace of every compact sample
    xc = np.empty(len(idx))
    for t in range(n_t):  # a loop over traces (one gather each), not over hits
        _gather(items[t][0], idx[sb[t] : sb[t + 1]], xc[sb[t] : sb[t + 1]])
    # peak groups: the blocks segment_features would split each trace's hits into
    ht = hb[tr]  # first hit of the trace of every hit
    cs = np.cumsum(n) - (np.cumsum(n) - n)[ht] if nh else n
    tot = np.append(sb[1:] - sb[:-1], 0)[tr]
    nht = (hb[1:] - hb[:-1])[tr]
    blk = np.where((tot > 2 * _CHUNK) & (nht > 1), cs // _CHUNK, 0)
    newg = np.ones(nh, dtype=bool)
    newg[1:] = (tr[1:] != tr[:-1]) | (blk[1:] != blk[:-1])
    groups = np.cumsum(newg) - 1
    thr_h = np.array([it[2] for it in items], float)[tr]
    clip_h = np.array([np.nan if it[3] is None else float(it[3]) for it in items])[tr]
    spans = HitSpans(fc, lc, ex, counts_h, thr_h, h, np.abs(xc[ex]))
    pk_c, pk_v = peak(xc, spans, pdt, group=groups)
    sampled = pk_v
    if interpolate:
        # one call per trace (and block): the BLAS product rounds differently with the
        # number of rows (1 ulp), and a trace's result must not depend on its neighbours
        pk_v = pk_v.copy()
        cuts = np.flatnonzero(np.diff(groups)) + 1
        for sl in np.split(np.arange(nh), cuts):
            pk_v[sl] = interpolated_peak(xc, pk_c[sl], fc[sl], lc[sl])
    has_clip = np.isfinite(clip_h)
    if has_clip.all():
        clip_flag = clipped(xc, spans, sampled, clip_h)
    elif not has_clip.any():
        clip_flag = clipped(xc, spans, sampled, None)
    else:  # traces with and without a full scale: each hit by its own trace's rule
        clip_flag = np.where(has_clip, clipped(xc, spans, sampled, np.where(has_clip, clip_h, 1)),
                             clipped(xc, spans, sampled, None))
    f: dict[str, np.ndarray] = {
        "first": first,
        "last": last,
        "peak": pk_c - fc + first,
        "amplitude_v": pk_v,
        "amplitude_db": amplitude_db(pk_v),
        "energy_eu": energy_eu(xc, fs, fc, lc),
        "signal_strength_vs": signal_strength_vs(xc, fs, fc, lc),
        "duration_s": duration_s(first, last, fs),
        "rise_time_s": rise_time_s(fc, pk_c, fs),
        "counts": counts(xc, spans),
        "clipped": clip_flag,
    }
    onset = first.astype(float)
    quality = np.full(nh, np.nan)
    used = np.full(nh, _FALLBACK, dtype=object)
    if picker != _FALLBACK:
        lo = first - half
        inside = np.flatnonzero((lo >= 0) & (lo + pick_window <= lens[tr]))
        # every window holds the same number of samples: all traces in one 2-D block
        win = np.empty((len(inside), pick_window))
        ib = np.searchsorted(tr[inside], np.arange(n_t + 1))
        cols = np.arange(pick_window)[None, :]
        for t in range(n_t):
            rows_t = inside[ib[t] : ib[t + 1]]
            win[ib[t] : ib[t + 1]] = items[t][0][lo[rows_t, None] + cols]
        on, q = _pick(win, fs, picker, options)
        good = np.isfinite(on)
        hi = inside[good]
        onset[hi] = (first[hi] - half) + on[good]
        quality[hi] = q[good]
        used[hi] = picker
    # pretrigger-like noise window: noise_n samples before the onset, after the previous hit
    # of the same trace; as rms_v: clipped into the trace, fewer than 8 samples give NaN
    stop = np.maximum(np.floor(onset).astype(np.int64), 0)
    prev_end = np.zeros(nh, np.int64)
    same = np.flatnonzero(tr[1:] == tr[:-1]) + 1
    prev_end[same] = last[same - 1] + 1
    s0 = np.maximum(np.maximum(stop - noise_n, prev_end), 0)
    s1 = np.minimum(stop, lens[tr])
    nn_all = np.maximum(s1 - s0, 0)
    ok = nn_all >= 8
    nn = nn_all[ok]
    nidx = _ranges(s0[ok], s1[ok])
    nx = np.empty(len(nidx))
    nb = np.append(np.cumsum(nn) - nn, len(nidx))[np.searchsorted(tr[ok], np.arange(n_t + 1))]
    for t in range(n_t):
        _gather(items[t][0], nidx[nb[t] : nb[t + 1]], nx[nb[t] : nb[t + 1]])
    rms = np.full(nh, np.nan)
    rms[ok] = np.sqrt(_seg_sum(np.square(nx), nn) / nn)
    f["rms_noise_v"] = rms
    f["snr_db"] = snr_db(f["amplitude_v"], rms)
    f["onset_sample"] = onset
    f["pick_quality"] = quality
    f["picker"] = used
    metas = [it[1] for it in items]
    f["record"] = np.array([m["record"] for m in metas], np.int64)[tr]
    f["file"] = np.array([m["file"] for m in metas], dtype=object)[tr]
    f["channel"] = np.array([m["channel"] for m in metas], np.int64)[tr]
    f["threshold_v"] = thr_h
    f["start_ns"] = np.array([m["start_ns"] for m in metas], np.int64)[tr]
    f["fs"] = np.full(nh, fs)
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
    if _DENSE_RECORDS and len(lengths) and bool(np.all(lengths == lengths[0])):
        return _triggered_dense(traces, fs, hdt=hdt, pdt=pdt, picker=picker, options=options,
                                interpolate=interpolate, clip_v=clip_v)
    if not all(_finite(t[0]) for t in traces):  # records detect_hits left unchecked
        raise _NonFinite("a record holds NaN/inf samples")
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
        equal = len(lengths) > 0 and bool(np.all(lengths == lengths[0]))
        for n in np.unique(lengths[has]):
            rows = np.flatnonzero(has & (lengths == n))
            if equal:  # records back to back: rows of a reshape, no index array
                x2 = x.reshape(len(lengths), int(n))
                block = x2 if len(rows) == len(lengths) else x2[rows]
            else:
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


def _triggered_dense(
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
    """Equal-length records, block after block of ~RECORD_BLOCK samples.

    Each block is copied into one reused buffer, measured row-wise
    (:func:`aekit.features.record_features`), picked (one 2-D call) and its noise RMS taken
    from the squares already computed, while it is in cache; no full-size array of all
    records is built (26 MB of fresh memory per 800 records of 4096 samples). Results are
    those of the flat path (features, picks and noise are per row; the picker gives each row
    the same onset whatever the other rows of the call are).
    """
    m, n = len(traces), len(traces[0][0])
    rows = max(1, min(m, RECORD_BLOCK // n))
    work = RecordWork(rows, n)
    thr = np.array([t[2] for t in traces], float)
    pre = np.array([t[1]["pretrigger"] for t in traces], np.int64)
    clip: float | np.ndarray | None = clip_v
    if clip is None:
        cl = [t[1]["clip_v"] for t in traces]
        clip = None if any(c is None for c in cl) else np.asarray(cl, float)
    parts: list[dict[str, np.ndarray]] = []
    sparse_rows: list[np.ndarray] = []
    sparse_x: list[np.ndarray] = []
    for b0 in range(0, m, rows):
        b1 = min(b0 + rows, m)
        mb = b1 - b0
        X = work.block(mb)
        for i in range(mb):  # a loop over records (copy into the block), not over samples
            X[i] = traces[b0 + i][0]
        f = record_features(
            X, fs, thr[b0:b1], hdt_samples=hdt, pdt_samples=pdt, interpolate=interpolate,
            clip_v=clip if clip is None or np.ndim(clip) == 0 else clip[b0:b1], work=work,
            defer_sparse=True,
        )
        if not f["finite"].all():
            raise _NonFinite("a record holds NaN/inf samples")
        sp = np.flatnonzero(f.pop("sparse"))
        if len(sp):  # measured together after the last block (one sparse call, not one per block)
            sparse_rows.append(sp + b0)
            sparse_x.append(X[sp])
        first = f["first"]
        has = first >= 0
        onset = first.astype(float)
        quality = np.full(mb, np.nan)
        used = np.full(mb, _FALLBACK, dtype=object)
        if picker != _FALLBACK and has.any():
            hr = np.flatnonzero(has)
            on, q = _pick(X if len(hr) == mb else X[hr], fs, picker, options)
            good = np.isfinite(on)
            onset[hr[good]] = on[good]
            quality[hr[good]] = q[good]
            used[hr[good]] = picker
        stop = noise_window_stop(first, np.full(mb, n), pre[b0:b1], onset)
        f["rms_noise_v"] = record_noise_rms(work, mb, stop)
        f["snr_db"] = snr_db(f["amplitude_v"], f["rms_noise_v"])
        f["onset_sample"] = onset
        f["pick_quality"] = quality
        f["picker"] = used
        del f["finite"]
        parts.append({k: v[has] for k, v in f.items()})
        parts[-1]["_row"] = np.flatnonzero(has) + b0
    row = np.concatenate([p["_row"] for p in parts])
    out = {k: np.concatenate([p[k] for p in parts]) for k in parts[0] if k != "_row"}
    if sparse_rows:
        sr = np.concatenate(sparse_rows)
        cl = None if clip is None else np.broadcast_to(np.asarray(clip, float), (m,))[sr]
        sub = sparse_record_features(np.concatenate(sparse_x), fs, thr[sr], hdt_samples=hdt,
                                     pdt_samples=pdt, interpolate=interpolate, clip_v=cl)
        # these rows all have a hit (their first exceedance opened it): in the output table
        merge_record_features(out, np.searchsorted(row, sr), sub, fs)
    for key in ("file", "channel", "record", "start_ns"):
        col = [traces[i][1][key] for i in row]
        out[key] = np.array(col, dtype=object if key == "file" else np.int64)
    out["threshold_v"] = thr[row]
    out["fs"] = np.full(len(row), fs)
    return out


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
    threshold_sample: int | None = None,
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
    threshold_sample : int, optional
        For the automatic threshold of a continuous trace of at least 2x this many samples:
        the MAD of about this many samples spread over the trace (:func:`spread_sample`,
        runs of 8; e.g. :data:`THRESHOLD_SAMPLE` = 16384) instead of all of them: cheaper
        on untied float data (the exact MAD then partitions the whole trace), little on integer
        counts (exact by counting). None (default): the exact whole-trace MAD. Error bound in
        docs/features.md.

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
    try:
        sample_ok = threshold_sample is None or (
            int(threshold_sample) == threshold_sample and threshold_sample >= 1024)
    except (TypeError, ValueError, OverflowError):
        sample_ok = False
    if not sample_ok:
        raise ParameterError(
            f"threshold_sample: must be None or an integer >= 1024 samples, got "
            f"{threshold_sample!r}"
        )
    name = _picker_name(picker)
    options = dict(picker_options or {})
    metas = [_meta(tr, i) for i, tr in enumerate(stream)]
    if run_t0_ns is None:
        run_t0_ns = min((m["t0_ns"] for m in metas), default=0)
    parts: list[dict[str, np.ndarray]] = []
    triggered: dict[float, list[tuple[np.ndarray, dict[str, Any], float]]] = {}
    # consecutive continuous traces of one sampling rate are measured together (trace order,
    # hence the row order before the final sort, is kept)
    batch: list[tuple[np.ndarray, dict[str, Any], float, float | None, np.ndarray]] = []
    batch_fs = 0.0
    abs_buf = np.empty(0)

    def flush() -> None:
        if batch:
            parts.append(
                _continuous_batch(
                    batch,
                    batch_fs,
                    hdt=hdt_s * batch_fs,
                    pdt=np.inf if pdt_s is None else pdt_s * batch_fs,
                    hlt=hlt_s * batch_fs,
                    picker=name,
                    options=options,
                    pick_window=max(round(pick_window_s * batch_fs), 16),
                    noise_n=max(round(noise_s * batch_fs), 8),
                    interpolate=interpolate,
                )
            )
            batch.clear()

    # triggered records whose threshold does not come from their samples are checked for
    # NaN/inf on their block, where the row maximum of |v| is computed anyway (saves a pass
    # and ~3 us per record); an error raised before that first reports the earliest
    # non-finite one of them, so errors come in the same order as with a check per trace here
    unchecked: list[tuple[np.ndarray, dict[str, Any], Any]] = []
    try:
        for tr, meta in zip(stream, metas, strict=True):
            fs = float(tr.stats.sampling_rate)
            if not fs > 0:
                raise InputError(f"{meta['file'] or tr.id}: sampling rate {fs} Hz is not usable")
            x = np.asarray(tr.data)
            if meta["layout"] != "continuous" or not _native_counts(x):
                # float64 so that no feature can overflow integer arithmetic (x**2 of int32);
                # continuous integer counts are kept: only the samples of hits, pick windows
                # and noise windows are gathered into float64 (the same values: exact)
                x = np.asarray(x, dtype=np.float64)
            if len(x) == 0:
                continue
            data_free = threshold_v is not None or threshold_db is not None or (
                math.isfinite(meta["threshold_v"]) and meta["threshold_v"] > 0)
            if meta["layout"] == "triggered":
                if data_free:
                    unchecked.append((x, meta, tr))
                    all_finite = True
                else:
                    all_finite = _finite(x)
            else:
                # |v| once, into a reused buffer (no fresh 0.8 MB per trace): its maximum proves
                # every sample finite (NaN and inf propagate through max), and the exceedances
                # are read from it once the threshold is known (one pass instead of three)
                a, abs_buf = _abs_into(x, abs_buf)
                all_finite = x.dtype.kind != "f" or math.isfinite(a.max())
            if not all_finite:
                raise _nonfinite_error(x, meta, tr)
            thr = _threshold(meta, x, threshold_v, threshold_db, threshold_sigma,
                             meta["pretrigger"], threshold_sample,
                             None if meta["layout"] == "triggered" else a)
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
            if batch and fs != batch_fs:
                flush()
            batch_fs = fs
            # |v| >= thr: the same samples as (x >= thr) | (x <= -thr), abs is exact
            batch.append((x, meta, thr, full, np.flatnonzero(_at_least(a, thr))))
        flush()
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
            parts.append(f)
    except AekitError as exc:
        for item in unchecked:
            if not _finite(item[0]):
                raise _nonfinite_error(*item) from None
        if isinstance(exc, _NonFinite):  # cannot happen: only unchecked rows raise it
            raise InputError("non-finite samples in a triggered record") from None
        raise
    return _assemble(parts, int(run_t0_ns))


def _assemble(parts: list[dict[str, np.ndarray]], run_t0_ns: int) -> pd.DataFrame:
    """One table from the column arrays of all parts: one DataFrame, one stable sort."""
    parts = [p for p in parts if len(p["onset_sample"])]
    if not parts:
        return _empty()
    col = {k: np.concatenate([p[k] for p in parts]) for k in HIT_COLUMNS if k in parts[0]}
    fs = np.concatenate([p["fs"] for p in parts])
    start_ns = np.concatenate([p["start_ns"] for p in parts]).astype(np.int64)
    # integer ns: the float product stays exact to < 1 ns for records up to ~1e7 s
    offset = np.rint(col["onset_sample"] * (1e9 / fs))
    onset_ns = start_ns + offset.astype(np.int64)
    col["onset_ns"] = onset_ns
    col["onset_s"] = (onset_ns - run_t0_ns) / 1e9
    col["counts"] = col["counts"].astype(np.int64)
    col["clipped"] = col["clipped"].astype(bool)
    col["channel"] = col["channel"].astype(np.int64)
    col["record"] = col["record"].astype(np.int64)
    # stable sort by onset then channel (np.lexsort is stable; the last key is the primary)
    order = np.lexsort((col["channel"], onset_ns))
    # string columns built as pandas' str arrays directly: the DataFrame then needs no dtype
    # inference on object columns
    text = {k: _str_array(col[k][order]) for k in _STR_COLUMNS}
    try:
        from pandas.api.internals import create_dataframe_from_blocks
    except ImportError:  # pandas < 3: one array per column
        out = {k: text[k] if k in text else col[k][order] for k in HIT_COLUMNS}
        return pd.DataFrame(out, copy=False)
    # one 2-D block per dtype, filled in sorted order: a DataFrame from a dict of 19 arrays
    # costs ~0.2 ms (per file: 1/20 of a whole MiniSEED read), from its blocks ~20 us
    columns, layout = _hit_layout()
    blocks: list[tuple[Any, np.ndarray]] = []
    for dtype, names, at in layout:
        block = np.empty((len(names), len(order)), dtype=dtype)
        for i, k in enumerate(names):
            np.take(col[k], order, out=block[i])
        blocks.append((block, at))
    blocks += [(text[k], np.array([HIT_COLUMNS.index(k)])) for k in _STR_COLUMNS]
    return create_dataframe_from_blocks(blocks, index=pd.RangeIndex(len(order)), columns=columns)


_STR_COLUMNS = ("file", "picker")
# the non-float64 numeric columns of the hit table (the str columns are _STR_COLUMNS)
_HIT_DTYPES = {"channel": np.int64, "record": np.int64, "onset_ns": np.int64,
               "counts": np.int64, "clipped": np.bool_}


@functools.cache
def _str_dtype() -> Any:
    return pd.array(np.array(["x"]), dtype="str").dtype


def _str_array(values: np.ndarray) -> Any:
    """pandas' ``str`` array of a 1-D array of Python strings.

    Through pyarrow when pandas stores ``str`` in it (pandas 3): ~18 us for a file's hits
    against ~130 us for ``pd.array(values.astype(str), dtype="str")``, same array.
    """
    dtype = _str_dtype()
    if getattr(dtype, "storage", None) == "pyarrow":
        import pyarrow as pa
        from pandas.arrays import ArrowStringArray

        try:
            arr = pa.array(values.astype(object), type=pa.large_string())
            return ArrowStringArray(pa.chunked_array([arr]), dtype=dtype)
        except (TypeError, pa.ArrowException):  # another pandas or pyarrow API: the slow way
            pass
    return pd.array(values.astype(str), dtype="str")


@functools.cache
def _hit_layout() -> tuple[pd.Index, list[tuple[Any, list[str], np.ndarray]]]:
    """Column Index (built once) and the (dtype, names, placements) of the numeric blocks."""
    groups: dict[Any, list[str]] = {}
    for k in HIT_COLUMNS:
        if k not in _STR_COLUMNS:
            groups.setdefault(_HIT_DTYPES.get(k, np.float64), []).append(k)
    layout = [(dt, names, np.array([HIT_COLUMNS.index(k) for k in names]))
              for dt, names in groups.items()]
    return pd.Index(HIT_COLUMNS), layout


def _empty() -> pd.DataFrame:
    dtypes = {**_HIT_DTYPES, **dict.fromkeys(_STR_COLUMNS, "str")}
    return pd.DataFrame({c: pd.Series(dtype=dtypes.get(c, np.float64)) for c in HIT_COLUMNS})
