"""Per-hit acoustic-emission features, vectorised over all hits (ASTM E1316 / EN 1330-9).

Definitions follow ``spec/signals.md`` section 2 exactly; each feature has one function here.
All functions work on one flat 1-D sample array ``x`` (volts) and per-hit sample ranges, so a
2-D block of triggered records (flattened row by row) and segments of one long continuous
trace are measured by the same code, without a Python loop over samples or hits: the
exceedances ``|v| >= thr`` are found once (:func:`hit_spans`), each hit's first/last one by
``np.searchsorted``; peak (PDT), counts and the clipping plateau are computed on the
exceedances only; energy and signal strength by ``np.add.reduceat`` over the hit samples.

Conventions
-----------
- A hit's signal runs from its first sample with ``|v| >= thr`` (*signal start*) to the last
  such sample before the first gap between exceedances longer than HDT (*signal end*); both
  ends are included in every integral (rectangle rule, ``dt = 1/fs``).
- Counts are rising crossings of ``+thr``: samples ``k`` in [start, end] with
  ``v[k] >= thr`` and ``v[k-1] < thr``; the start sample counts if ``v[start] >= +thr``
  (no hysteresis; Vallen hardware counts ~0.3-1.5 % fewer on the sample data, see
  docs/features.md).
- The peak is the largest ``|v|`` in [start, end]; with a peak definition time PDT the search
  stops at the first new maximum that is not exceeded within PDT (Vallen's PDT), earliest
  sample on ties.
- 1 eu = 1e-14 V^2 s (Vallen); dB_AE = 20 log10(A / 1 uV).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from aekit.errors import ParameterError

__all__ = [
    "EU_V2S",
    "HitSpans",
    "RecordWork",
    "amplitude_db",
    "clipped",
    "counts",
    "duration_s",
    "energy_eu",
    "hit_features",
    "hit_spans",
    "interpolated_peak",
    "noise_window_stop",
    "peak",
    "record_features",
    "record_noise_rms",
    "rise_time_s",
    "rms_v",
    "segment_features",
    "signal_bounds",
    "signal_strength_vs",
    "snr_db",
]

EU_V2S = 1e-14  # 1 energy unit (Vallen eu) in V^2 s
_CHUNK = 1 << 18  # samples per block in segment_features
RECORD_BLOCK = 1 << 18  # samples per block of records in the dense path (2 MB float64: in L2)
_UV = 1e-6  # reference of dB_AE: 1 microvolt at the sensor


# ----------------------------------------------------------------------------- segment helpers
def _ranges(start: np.ndarray, stop: np.ndarray) -> np.ndarray:
    """Concatenation of ``arange(start[i], stop[i])`` for all i (empty where stop <= start)."""
    n = np.maximum(stop - start, 0)
    total = int(n.sum())
    if total == 0:
        return np.zeros(0, dtype=np.int64)
    off = np.cumsum(n) - n
    # position within the concatenation minus the segment offset, plus the segment start
    return np.arange(total, dtype=np.int64) + np.repeat(start - off, n)


def _seg_reduce(
    ufunc: np.ufunc, values: np.ndarray, lengths: np.ndarray, empty: float
) -> np.ndarray:
    """``ufunc.reduce`` over consecutive segments of ``values`` (``empty`` for empty ones)."""
    out = np.full(len(lengths), empty, dtype=np.result_type(values.dtype, np.float64))
    nonempty = lengths > 0
    if not nonempty.any():
        return out
    off = (np.cumsum(lengths) - lengths)[nonempty]
    # reduceat reduces values[off[i]:off[i+1]]; only non-empty segments are passed, so the
    # offsets are strictly increasing and the last one runs to the end of values
    out[nonempty] = ufunc.reduceat(values, off)
    return out


def _seg_sum(values: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Sums of consecutive segments of ``values`` with the given lengths (0 for empty ones)."""
    return _seg_reduce(np.add, values, lengths, 0.0)


# ----------------------------------------------------------------------------- definitions
def amplitude_db(amplitude_v: np.ndarray | float) -> np.ndarray:
    """Peak amplitude in dB_AE: ``20 log10(A / 1 uV)``; ``A`` in volts at the sensor."""
    a = np.asarray(amplitude_v, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        return 20.0 * np.log10(a / _UV)


def snr_db(amplitude_v: np.ndarray, rms_noise_v: np.ndarray) -> np.ndarray:
    """Signal-to-noise ratio ``20 log10(A / rms_noise)`` in dB (NaN where the RMS is unknown)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return 20.0 * np.log10(np.asarray(amplitude_v, float) / np.asarray(rms_noise_v, float))


def duration_s(start: np.ndarray, end: np.ndarray, fs: float) -> np.ndarray:
    """Duration ``(end - start) / fs`` in seconds between first and last exceedance (samples)."""
    return (np.asarray(end) - np.asarray(start)) / float(fs)


def rise_time_s(start: np.ndarray, peak_index: np.ndarray, fs: float) -> np.ndarray:
    """Rise time ``(peak - start) / fs`` in seconds from the first exceedance to the peak."""
    return (np.asarray(peak_index) - np.asarray(start)) / float(fs)


def _span_reduce(
    ufunc: np.ufunc, f, x: np.ndarray, start: np.ndarray, end: np.ndarray
) -> np.ndarray:
    """``ufunc.reduce(f(x[start:end+1]))`` per hit; NaN where there is no hit (start < 0).

    Hits covering a large part of ``x`` (triggered records) are reduced in place with
    ``reduceat`` on boundary pairs; sparse hits in a long trace are gathered first, so that
    ``f`` never runs over samples outside the hits.
    """
    start = np.asarray(start, np.int64)
    end = np.asarray(end, np.int64)
    ok = (start >= 0) & (end >= start)
    out = np.full(len(start), np.nan)
    if not ok.any():
        return out
    s, e = start[ok], end[ok]
    n = e - s + 1
    if 4 * int(n.sum()) >= len(x):
        v = np.empty(len(x) + 1)
        f(x, out=v[:-1])
        v[-1] = 0.0  # so that end + 1 == len(x) is a valid reduceat index
        idx = np.empty(2 * len(s), np.int64)
        idx[0::2], idx[1::2] = s, e + 1
        out[ok] = ufunc.reduceat(v, idx)[0::2]
    else:
        out[ok] = _seg_reduce(ufunc, f(x[_ranges(s, e + 1)]), n, np.nan)
    return out


def energy_eu(x: np.ndarray, fs: float, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Energy ``sum(v^2) / fs`` over samples [start, end] (inclusive), in eu (1e-14 V^2 s).

    ``x`` in volts. Equals the Mistras absolute energy in aJ on 10 kOhm.
    """
    return _span_reduce(np.add, np.square, x, start, end) / (fs * EU_V2S)


def signal_strength_vs(x: np.ndarray, fs: float, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Signal strength (MARSE) ``sum(|v|) / fs`` over samples [start, end], in V s.

    This rectified area is the paper's AE "energy" (integral of the amplitude after the onset).
    """
    return _span_reduce(np.add, np.abs, x, start, end) / fs


def rms_v(x: np.ndarray, start: np.ndarray, stop: np.ndarray, min_samples: int = 8) -> np.ndarray:
    """RMS ``sqrt(mean(v^2))`` in volts over the half-open windows [start, stop).

    Windows with fewer than ``min_samples`` samples give NaN (too short to mean anything).
    """
    start = np.maximum(np.asarray(start, np.int64), 0)
    stop = np.minimum(np.asarray(stop, np.int64), len(x))
    n = np.maximum(stop - start, 0)
    ok = n >= min_samples
    out = np.full(len(start), np.nan)
    idx = _ranges(start[ok], stop[ok])
    out[ok] = np.sqrt(_seg_sum(np.square(x[idx]), n[ok]) / n[ok])
    return out


@dataclass(frozen=True)
class HitSpans:
    """Where the hits are: one per window, described by their threshold exceedances.

    Attributes
    ----------
    first, last : ndarray of int64
        First and last exceedance (absolute sample index) of each window's hit; -1 for none.
    ex : ndarray of int64
        Sample indices of all exceedances inside the hits, hit after hit (windows with a hit,
        in window order), increasing within a hit.
    n_ex : ndarray of int64
        Number of exceedances per hit (windows with a hit only).
    threshold_v : ndarray
        Threshold per window (volts).
    """

    first: np.ndarray
    last: np.ndarray
    ex: np.ndarray
    n_ex: np.ndarray
    threshold_v: np.ndarray
    h: np.ndarray  # hit number (0 .. n_hits-1) of every entry of ex
    a: np.ndarray  # |v| at every entry of ex (volts)

    @property
    def valid(self) -> np.ndarray:
        return self.first >= 0

    def labels(self) -> np.ndarray:
        """Hit number (0 .. n_hits-1) of every entry of ``ex``."""
        return self.h

    def offsets(self) -> np.ndarray:
        return np.cumsum(self.n_ex) - self.n_ex


def _exceedances(
    x: np.ndarray, thr: np.ndarray, s: np.ndarray, e: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Positions with ``|v| >= thr`` inside sorted disjoint windows [s, e), and their window."""
    n = np.maximum(e - s, 0)
    if 4 * int(n.sum()) >= len(x):  # windows cover most of x: test every sample once
        if len(thr) == 0 or np.all(thr == thr[0]):
            pos = np.flatnonzero(np.abs(x) >= (thr[0] if len(thr) else np.inf))
        else:
            tp = np.full(len(x), np.inf)
            tp[_ranges(s, e)] = np.repeat(thr, n)
            pos = np.flatnonzero(np.abs(x) >= tp)
        if len(s) and np.all(s[1:] == e[:-1]):  # windows tile [s0, e_last): records
            pos = pos[np.searchsorted(pos, s[0]) : np.searchsorted(pos, e[-1])]
            if np.all(n == n[0]):  # equal record lengths (a 2-D block): window by division
                return pos, (pos - s[0]) // max(int(n[0]), 1)
            return pos, np.searchsorted(s, pos, side="right") - 1
        w = np.searchsorted(s, pos, side="right") - 1
        keep = (w >= 0) & (pos < e[np.maximum(w, 0)])
        return pos[keep], w[keep]
    idx = _ranges(s, e)
    above = np.abs(x[idx]) >= np.repeat(thr, n)
    return idx[above], np.repeat(np.arange(len(s)), n)[above]


def hit_spans(
    x: np.ndarray,
    threshold_v: np.ndarray | float,
    start: np.ndarray,
    stop: np.ndarray,
    hdt_samples: float = np.inf,
) -> HitSpans:
    """Find the hit that opens in each window: its threshold exceedances ``|v| >= thr``.

    Parameters
    ----------
    x : ndarray
        Samples in volts (1-D).
    threshold_v : float or ndarray
        Threshold in volts, scalar or one per window.
    start, stop : ndarray of int
        Half-open, disjoint sample windows [start, stop) to search.
    hdt_samples : float
        Hit definition time in samples (Vallen DDT): the hit ends at the last exceedance before
        the first gap between exceedances longer than this. ``inf``: last exceedance in window.
    """
    start = np.asarray(start, np.int64)
    stop = np.asarray(stop, np.int64)
    n_w = len(start)
    thr = np.ascontiguousarray(np.broadcast_to(np.asarray(threshold_v, float), (n_w,)))
    o = np.argsort(start, kind="stable")
    s_o, e_o = start[o], stop[o]
    if n_w > 1 and np.any(s_o[1:] < e_o[:-1]):
        raise ParameterError("windows: hit windows must not overlap")
    pos, w = _exceedances(x, thr[o], s_o, e_o)
    ar = np.arange(n_w)
    j0 = np.searchsorted(w, ar, side="left")
    j1 = np.searchsorted(w, ar, side="right") - 1  # last exceedance inside the window
    has = j1 >= j0
    # a run of exceedances ends where the next one is more than HDT later or in another window
    brk = np.ones(len(pos), dtype=bool)
    brk[:-1] = (np.diff(pos) > hdt_samples) | (np.diff(w) != 0)
    bi = np.flatnonzero(brk)
    jend = np.full(n_w, -1, np.int64)
    jend[has] = bi[np.searchsorted(bi, j0[has])]
    # back to the caller's window order
    first = np.full(n_w, -1, np.int64)
    last = np.full(n_w, -1, np.int64)
    oj0 = np.full(n_w, 0, np.int64)
    ojend = np.full(n_w, -1, np.int64)
    first[o[has]] = pos[j0[has]]
    last[o[has]] = pos[jend[has]]
    oj0[o[has]], ojend[o[has]] = j0[has], jend[has]
    vi = np.flatnonzero(first >= 0)
    n_ex = ojend[vi] - oj0[vi] + 1
    ex = pos[_ranges(oj0[vi], ojend[vi] + 1)]
    h = np.repeat(np.arange(len(vi)), n_ex)
    return HitSpans(first, last, ex, n_ex, thr, h, np.abs(x[ex]))


def signal_bounds(
    x: np.ndarray,
    threshold_v: np.ndarray | float,
    start: np.ndarray,
    stop: np.ndarray,
    hdt_samples: float = np.inf,
) -> tuple[np.ndarray, np.ndarray]:
    """Signal start and end: first and last exceedance of each window's hit (-1 for none)."""
    sp = hit_spans(x, threshold_v, start, stop, hdt_samples)
    return sp.first, sp.last


def peak(
    x: np.ndarray,
    spans: HitSpans,
    pdt_samples: float = np.inf,
    group: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Peak sample index and peak amplitude ``|v|`` (volts) of each hit.

    With a finite peak definition time (samples) the search stops at the first new running
    maximum that is not exceeded within PDT; ties resolve to the earliest sample. Windows
    without a hit give index -1 and NaN. Only exceedances can be new maxima (the first sample
    of a hit already reaches the threshold), so the search runs over ``spans.ex``.

    ``group`` (one non-decreasing label per window, e.g. the trace of each hit when the hits of
    several traces are measured in one call): the hits of each group are keyed and scanned as
    if that group were measured alone, so batching gives bit-identical results to one call per
    group (the scaled key below rounds with the largest ``|v|`` and hit number of the call).
    """
    n_w = len(spans.first)
    index = np.full(n_w, -1, dtype=np.int64)
    value = np.full(n_w, np.nan)
    if len(spans.n_ex) == 0:
        return index, value
    ex, a, h = spans.ex, spans.a, spans.h
    # segmented running maximum: hit h lives in [2h, 2h+1] after scaling, so the maximum never
    # leaks across hits (relative resolution ~ 2 n_hits * 1e-16, far below any ADC step)
    if group is None:
        scale = float(a.max()) or 1.0
        v = a / scale + 2.0 * h
        run = np.maximum.accumulate(v)
    else:
        g = np.asarray(group)[np.flatnonzero(spans.valid)][h]
        cuts = np.flatnonzero(g[1:] != g[:-1]) + 1
        v = np.empty(len(a))
        run = np.empty(len(a))
        # a loop over groups (traces), not over hits or samples
        for b0, b1 in zip(np.r_[0, cuts], np.r_[cuts, len(a)], strict=True):
            scale = float(a[b0:b1].max()) or 1.0
            v[b0:b1] = a[b0:b1] / scale + 2.0 * (h[b0:b1] - h[b0])
            run[b0:b1] = np.maximum.accumulate(v[b0:b1])
    new = np.empty(len(v), dtype=bool)
    new[0] = True
    new[1:] = v[1:] > run[:-1]  # strictly larger: earliest sample wins ties
    first = spans.offsets()
    new[first] = True
    rec = np.flatnonzero(new)
    rh = h[rec]
    # stop at record k if the next record of the same hit comes later than PDT
    stop = np.ones(len(rec), dtype=bool)
    stop[:-1] = (np.diff(ex[rec]) > pdt_samples) | (np.diff(rh) != 0)
    si = np.flatnonzero(stop)
    k0 = np.searchsorted(rec, first)
    pk = rec[si[np.searchsorted(si, k0)]]
    vi = np.flatnonzero(spans.valid)
    index[vi] = ex[pk]
    value[vi] = a[pk]
    return index, value


def counts(x: np.ndarray, spans: HitSpans) -> np.ndarray:
    """Counts: rising crossings of ``+thr`` in each hit's samples [start, end] (int64).

    A sample ``k > start`` counts when ``v[k] >= thr > v[k-1]``; the start sample counts when
    ``v[start] >= thr`` (the hit opened on a positive excursion). No hysteresis. Computed on
    the positive exceedances: one counts unless the sample before it is one too.
    """
    out = np.zeros(len(spans.first), dtype=np.int64)
    if len(spans.n_ex) == 0:
        return out
    h = spans.h
    p = np.flatnonzero(x[spans.ex] > 0)  # an exceedance with v > 0 has v >= +thr
    hp, xp = h[p], spans.ex[p]
    rising = np.ones(len(p), dtype=bool)
    rising[1:] = (hp[1:] != hp[:-1]) | (xp[1:] - xp[:-1] > 1)
    out[spans.valid] = np.bincount(hp[rising], minlength=len(spans.n_ex))
    return out


def _interp_matrix(half: int, span: int, steps: int) -> np.ndarray:
    """Kaiser-windowed sinc weights: rows evaluate offsets in [-span, span] on a 1/steps grid,
    columns are the taps -(half + span) .. half + span around the sampled peak."""
    d = np.linspace(-span, span, 2 * span * steps + 1)
    k = np.arange(-(half + span), half + span + 1)
    u = d[:, None] - k[None, :]
    # Kaiser window (beta 8.6) centred on each evaluation point, zero beyond `half` taps
    arg = np.clip(1.0 - (u / half) ** 2, 0.0, None)
    win = np.where(np.abs(u) < half, np.i0(8.6 * np.sqrt(arg)) / np.i0(8.6), 0.0)
    return np.sinc(u) * win


# the true crest can sit on the neighbouring half-cycle of the sampled maximum (1.7 samples
# away at f = 0.3 fs): search 3 samples either side
_INTERP = _interp_matrix(16, 3, 32)


def interpolated_peak(
    x: np.ndarray, peak_index: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> np.ndarray:
    """Band-limited (windowed-sinc) estimate of the true peak ``|v|`` near each sampled peak.

    Evaluates the Kaiser-windowed sinc interpolant (16 taps each side) on a 1/32-sample grid
    within 3 samples of ``peak_index``; samples outside [lo, hi] (the record or trace) are
    treated as 0. Returns volts, never below the sampled peak. At 150 kHz sampled at 500 kHz
    the sampled peak can lose 41 %; this recovers it to < 1 % (tests/test_features.py).
    """
    m = _INTERP
    half = (m.shape[1] - 1) // 2
    p = np.asarray(peak_index, np.int64)
    out = np.full(len(p), np.nan)
    ok = p >= 0
    if not ok.any():
        return out
    taps = p[ok, None] + np.arange(-half, half + 1)[None, :]
    inside = (taps >= np.asarray(lo)[ok, None]) & (taps <= np.asarray(hi)[ok, None])
    w = np.where(inside, x[np.clip(taps, 0, len(x) - 1)], 0.0)
    est = np.abs(w @ m.T).max(axis=1)
    out[ok] = np.maximum(est, np.abs(x[p[ok]]))
    return out


def clipped(
    x: np.ndarray,
    spans: HitSpans,
    peak_v: np.ndarray,
    clip_v: float | np.ndarray | None = None,
    run: int = 3,
) -> np.ndarray:
    """Whether a hit has saturated samples (flagged, not rejected).

    With ``clip_v`` (the recorder's full-scale voltage): any ``|v| >= clip_v`` in the hit.
    Without: a run of ``run`` or more consecutive samples at exactly the (sampled) peak
    ``|v|`` in a hit that takes at least 256 distinct ``|v|`` levels, so that the flat crest
    of a coarsely quantised signal a few ADC steps above threshold is not mistaken for
    clipping.
    """
    out = np.zeros(len(spans.first), dtype=bool)
    if len(spans.n_ex) == 0:
        return out
    vi = np.flatnonzero(spans.valid)
    h, a = spans.h, spans.a
    if clip_v is not None:
        c = np.broadcast_to(np.asarray(clip_v, float), spans.first.shape)[vi]
        hit = np.bincount(h[a >= c[h]], minlength=len(vi)) > 0
        out[vi] = hit
        return out
    # samples at exactly the sampled peak (few), then runs of `run` consecutive ones
    at = np.flatnonzero(a == np.asarray(peak_v, float)[vi][h])
    ex_at, h_at = spans.ex[at], h[at]
    ok = np.ones(len(at), dtype=bool)
    for j in range(1, run):  # loop over the run length (3), not over samples
        nxt = np.zeros(len(at), dtype=bool)
        nxt[:-j] = (ex_at[j:] - ex_at[:-j] == j) & (h_at[j:] == h_at[:-j])
        ok &= nxt
    h = h_at
    has_run = np.bincount(h[ok], minlength=len(vi)) > 0
    cand = np.flatnonzero(has_run)
    if len(cand):
        has_run[cand] = _distinct_levels(x, spans.first[vi[cand]], spans.last[vi[cand]]) >= 256
    out[vi] = has_run
    return out


def _distinct_levels(x: np.ndarray, s: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Number of distinct ``|v|`` values in each span [s, e] of ``x`` (for the few plateau hits)."""
    n = e - s + 1
    hv = np.repeat(np.arange(len(s)), n)
    av = np.abs(x[_ranges(s, e + 1)])
    key = np.lexsort((av, hv))
    hv, av = hv[key], av[key]
    new = np.ones(len(av), dtype=bool)
    new[1:] = (hv[1:] != hv[:-1]) | (av[1:] != av[:-1])
    return np.bincount(hv[new], minlength=len(s))


def segment_features(
    x: np.ndarray,
    fs: float,
    threshold_v: float | np.ndarray,
    start: np.ndarray,
    stop: np.ndarray,
    *,
    noise_start: np.ndarray | None = None,
    noise_stop: np.ndarray | None = None,
    hdt_samples: float = np.inf,
    pdt_samples: float = np.inf,
    interpolate: bool = False,
    clip_v: float | np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Features of the hit that opens in each window [start, stop) of one flat sample array.

    The common core of :func:`hit_features` (records) and :func:`aekit.hits.detect_hits`
    (continuous traces). ``x`` in volts, windows and noise windows in sample indices of ``x``
    (disjoint hit windows), HDT/PDT in samples. Returns arrays keyed by the hit-table column
    names plus ``first``, ``last`` and ``peak`` (absolute sample indices, -1 without a hit).
    """
    start = np.asarray(start, np.int64)
    stop = np.asarray(stop, np.int64)
    thr = np.ascontiguousarray(np.broadcast_to(np.asarray(threshold_v, float), start.shape))
    clip = None if clip_v is None else np.broadcast_to(np.asarray(clip_v, float), start.shape)
    lengths = np.maximum(stop - start, 0)
    if int(lengths.sum()) > 2 * _CHUNK and len(start) > 1:
        # blocks of about _CHUNK samples: the arrays of one block stay in cache, which on
        # 16 M samples of records was 2-3x faster than one pass over everything
        order = np.argsort(start, kind="stable")
        block = np.cumsum(lengths[order]) // _CHUNK
        cuts = np.flatnonzero(np.diff(block)) + 1
        parts = []
        for idx in np.split(order, cuts):
            ns = None if noise_start is None else np.asarray(noise_start)[idx]
            ne = None if noise_stop is None else np.asarray(noise_stop)[idx]
            lo = int(start[idx].min() if ns is None else min(start[idx].min(), ns.min()))
            hi = int(stop[idx].max() if ne is None else max(stop[idx].max(), ne.max()))
            lo, hi = max(lo, 0), min(hi, len(x))
            sub = segment_features(
                x[lo:hi],
                fs,
                thr[idx],
                start[idx] - lo,
                stop[idx] - lo,
                noise_start=None if ns is None else ns - lo,
                noise_stop=None if ne is None else ne - lo,
                hdt_samples=hdt_samples,
                pdt_samples=pdt_samples,
                interpolate=interpolate,
                clip_v=None if clip is None else clip[idx],
            )
            for key in ("first", "last", "peak"):
                sub[key] = np.where(sub[key] >= 0, sub[key] + lo, -1)
            parts.append((idx, sub))
        out = {k: np.empty(len(start), dtype=v.dtype) for k, v in parts[0][1].items()}
        for idx, sub in parts:
            for k, v in sub.items():
                out[k][idx] = v
        return out
    spans = hit_spans(x, thr, start, stop, hdt_samples)
    first, last = spans.first, spans.last
    pk_i, pk_v = peak(x, spans, pdt_samples)
    sampled = pk_v
    if interpolate:
        pk_v = interpolated_peak(x, pk_i, start, stop - 1)
    has = first >= 0
    if noise_start is None or noise_stop is None:
        noise = np.full(len(start), np.nan)
    else:
        noise = rms_v(x, noise_start, noise_stop)
    return {
        "first": first,
        "last": last,
        "peak": pk_i,
        "amplitude_v": pk_v,
        "amplitude_db": amplitude_db(pk_v),
        "energy_eu": energy_eu(x, fs, first, last),
        "signal_strength_vs": signal_strength_vs(x, fs, first, last),
        "duration_s": np.where(has, duration_s(first, last, fs), np.nan),
        "rise_time_s": np.where(has, rise_time_s(first, pk_i, fs), np.nan),
        "counts": counts(x, spans),
        "rms_noise_v": noise,
        "snr_db": snr_db(pk_v, noise),
        "clipped": clipped(x, spans, sampled, clip),
    }


# ----------------------------------------------------------------------------- dense records
class RecordWork:
    """Work buffers of :func:`record_features` for blocks of up to ``rows`` records of ``n``.

    Allocated once per call of the caller and reused block after block: in this VM memory
    never touched before costs ~2.6 ms/MB on first touch, reused memory ~0.2 ms/MB, so fresh
    full-size temporaries per block would cost more than the arithmetic.
    """

    def __init__(self, rows: int, n: int) -> None:
        self.rows, self.n = int(rows), int(n)
        size = self.rows * self.n
        self.x = np.empty(size)  # the records of a block, copied in by the caller
        self.abs = np.empty(size + 1)  # |v|, plus one 0 so that end + 1 == size is valid
        self.sq = np.empty(size + 1)  # v^2, kept for the noise RMS after the pick
        self.e = np.empty(size, dtype=bool)  # |v| >= thr
        self.p = np.empty(size, dtype=bool)  # v >= +thr
        self.d = np.empty(size, dtype=bool)  # rising edges of p

    def block(self, m: int) -> np.ndarray:
        """The (m, n) record buffer of a block (m <= rows)."""
        return self.x[: m * self.n].reshape(m, self.n)


def _rows(buf: np.ndarray, m: int, n: int) -> np.ndarray:
    return buf[: m * n].reshape(m, n)


def _last_true(e: np.ndarray) -> np.ndarray:
    """Index of the last True in each row of a C-contiguous bool array (row of no True: n-1)."""
    m, n = e.shape
    if n % 8 or n < 8:
        return n - 1 - e[:, ::-1].argmax(axis=1)
    # 8 bytes per word: find the last non-zero word (8x less data), then the byte in it
    nz = e.view(np.uint64) != 0
    w = nz.shape[1] - 1 - nz[:, ::-1].argmax(axis=1)
    cols = 8 * w[:, None] + np.arange(8)[None, :]
    byte = 7 - e[np.arange(m)[:, None], cols][:, ::-1].argmax(axis=1)
    return 8 * w + byte


def _row_counts(d: np.ndarray) -> np.ndarray:
    """Number of True per row of a C-contiguous bool array (int64)."""
    if d.shape[1] % 8 == 0:
        # each byte is 0 or 1: the popcount of a word is the number of True bytes in it
        return np.add.reduce(np.bitwise_count(d.view(np.uint64)), axis=1, dtype=np.int64)
    return np.count_nonzero(d, axis=1).astype(np.int64)


def record_features(
    X: np.ndarray,
    fs: float,
    threshold_v: float | np.ndarray,
    *,
    hdt_samples: float = np.inf,
    pdt_samples: float = np.inf,
    interpolate: bool = False,
    clip_v: float | np.ndarray | None = None,
    work: RecordWork | None = None,
    defer_sparse: bool = False,
) -> dict[str, np.ndarray]:
    """Features of the first hit of each row of a 2-D block of equal-length records.

    The same definitions and results as :func:`segment_features` on the flattened rows (one
    window per row), computed row-wise on the dense block: on triggered records about half of
    the samples exceed the threshold, so the sparse machinery (index arrays over the
    exceedances) costs more than a few passes over the block. A hit ends at the last
    exceedance of its row unless a gap between exceedances may exceed HDT (``last - first >
    HDT``), and its PDT peak is the row's maximum unless a gap between running maxima may
    exceed PDT (``argmax - first > PDT``); the rare rows where either can happen are measured
    by :func:`segment_features`. The PDT peak of the other rows is the earliest maximum
    (exact comparisons; the sparse path compares scaled keys, equal unless two |v| differ by
    less than ~1e-14 relative).

    Parameters
    ----------
    X : ndarray, shape (m, n)
        Records in volts (C-contiguous float64).
    fs : float
        Sampling rate, Hz.
    threshold_v : float or ndarray
        Threshold per record (V), > 0.
    hdt_samples, pdt_samples : float
        Hit and peak definition times in samples.
    interpolate : bool
        Band-limited peak interpolation (:func:`interpolated_peak`).
    clip_v : float or ndarray, optional
        Full scale (V) for the ``clipped`` flag, else the plateau rule of :func:`clipped`.
    work : RecordWork, optional
        Buffers to reuse (allocated here when not given). ``work.sq`` holds ``X**2`` on
        return, for :func:`record_noise_rms`.
    defer_sparse : bool
        Leave the rows that need the sparse path unmeasured and flag them in ``sparse``: the
        caller collects them over many blocks and measures them in one
        :func:`sparse_record_features` call (its fixed cost is ~0.3 ms per call), then
        :func:`merge_record_features`. ``first`` and ``finite`` of those rows are final.

    Returns
    -------
    dict
        The keys of :func:`segment_features`; ``first``, ``last`` and ``peak`` are sample
        indices in the row (-1 without a hit); ``rms_noise_v`` and ``snr_db`` are NaN; plus
        ``finite``: whether every sample of the row is finite (the features of a row with a
        NaN/inf sample are not meaningful).
    """
    X = np.ascontiguousarray(X, dtype=np.float64)
    m, n = X.shape
    if work is None or work.n != n or work.rows < m:
        work = RecordWork(max(m, 1), n)
    thr = np.ascontiguousarray(np.broadcast_to(np.asarray(threshold_v, float), (m,)))
    clip = None if clip_v is None else np.broadcast_to(np.asarray(clip_v, float), (m,))
    # a scalar comparison is ~6x faster than one against a column of thresholds
    t_cmp = thr[0] if m and bool(np.all(thr == thr[0])) else thr[:, None]
    r = np.arange(m)
    A = np.abs(X, out=_rows(work.abs, m, n))
    work.abs[m * n] = 0.0
    E = np.greater_equal(A, t_cmp, out=_rows(work.e, m, n))
    first = E.argmax(axis=1)
    has = E[r, first] if m else np.zeros(0, bool)
    last = _last_true(E)
    g = A.argmax(axis=1)  # earliest maximum of the row
    pk_v = A[r, g]  # NaN (argmax stops at a NaN) or inf when a sample is not finite
    finite = np.isfinite(pk_v)
    # rows with NaN/inf are flagged (``finite``), not measured by the sparse path
    hard = has & finite & ((last - first > hdt_samples) | (g - first > pdt_samples))
    dense = has & ~hard
    # counts: runs of v >= +thr in the row (outside the hit no sample reaches the threshold)
    P = np.greater_equal(X, t_cmp, out=_rows(work.p, m, n))
    D = _rows(work.d, m, n)
    np.greater(P[:, 1:], P[:, :-1], out=D[:, :-1])
    D[:, -1] = False
    cnt = _row_counts(D) + P[:, 0]
    # energy and signal strength: sums over [first, last], pairwise per span as reduceat does
    S = np.square(X, out=_rows(work.sq, m, n))
    work.sq[m * n] = 0.0
    di = np.flatnonzero(dense)
    idx = np.empty(2 * len(di), np.int64)
    idx[0::2] = di * n + first[di]
    idx[1::2] = di * n + last[di] + 1
    energy = np.full(m, np.nan)
    strength = np.full(m, np.nan)
    if len(di):
        energy[di] = np.add.reduceat(work.sq, idx)[0::2]
        strength[di] = np.add.reduceat(work.abs, idx)[0::2]
    energy /= fs * EU_V2S
    strength /= fs
    del S
    # clipping: the row maximum is the hit's maximum (dense rows), or a plateau at the peak
    clip_flag = np.zeros(m, dtype=bool)
    if clip is not None:
        clip_flag[di] = pk_v[di] >= clip[di]
    elif len(di):
        at = np.flatnonzero(np.where(dense, pk_v, np.inf)[:, None] == A)
        run3 = np.flatnonzero((at[2:] - at[:-2] == 2) & (at[2:] // n == at[:-2] // n))
        cand = np.unique(at[run3] // n)
        if len(cand):
            lv = _distinct_levels(X.ravel(), cand * n + first[cand], cand * n + last[cand])
            clip_flag[cand] = lv >= 256
    sampled = np.where(has, pk_v, np.nan)
    amp = sampled
    if interpolate:
        pi = np.where(dense, r * n + g, -1)
        amp = interpolated_peak(X.ravel(), pi, r * n, r * n + n - 1)
    out = {
        "first": np.where(has, first, -1),
        "last": np.where(has, last, -1),
        "peak": np.where(has, g, -1),
        "amplitude_v": amp,
        "energy_eu": energy,
        "signal_strength_vs": strength,
        "counts": np.where(dense, cnt, 0),
        "clipped": clip_flag,
    }
    hi = np.flatnonzero(hard)
    if len(hi) and not defer_sparse:  # gaps that HDT or PDT may cut: the sparse path
        sub = sparse_record_features(
            X[hi], fs, thr[hi], hdt_samples=hdt_samples, pdt_samples=pdt_samples,
            interpolate=interpolate, clip_v=None if clip is None else clip[hi],
        )
        merge_record_features(out, hi, sub, fs)
    out["amplitude_db"] = amplitude_db(out["amplitude_v"])
    out["duration_s"] = np.where(has, duration_s(out["first"], out["last"], fs), np.nan)
    out["rise_time_s"] = np.where(has, rise_time_s(out["first"], out["peak"], fs), np.nan)
    out["rms_noise_v"] = np.full(m, np.nan)
    out["snr_db"] = np.full(m, np.nan)
    out["finite"] = finite
    if defer_sparse:
        out["sparse"] = hard
    return out


_SPARSE_KEYS = ("first", "last", "peak", "amplitude_v", "energy_eu", "signal_strength_vs",
                "counts", "clipped")


def sparse_record_features(
    X: np.ndarray,
    fs: float,
    thr: np.ndarray,
    *,
    hdt_samples: float,
    pdt_samples: float,
    interpolate: bool,
    clip_v: np.ndarray | None,
) -> dict[str, np.ndarray]:
    """The :func:`segment_features` of the rows of ``X`` (one window per row), sample
    indices relative to the row: the rows :func:`record_features` cannot measure densely."""
    m, n = X.shape
    s0 = np.arange(m, dtype=np.int64) * n
    sub = segment_features(
        np.ascontiguousarray(X).ravel(), fs, thr, s0, s0 + n, hdt_samples=hdt_samples,
        pdt_samples=pdt_samples, interpolate=interpolate, clip_v=clip_v,
    )
    for key in ("first", "last", "peak"):
        sub[key] = np.where(sub[key] >= 0, sub[key] - s0, -1)
    return sub


def merge_record_features(
    out: dict[str, np.ndarray], at: np.ndarray, sub: dict[str, np.ndarray], fs: float
) -> None:
    """Write :func:`sparse_record_features` results into rows ``at`` of ``out`` (in place);
    the derived columns (dB, duration, rise time, SNR) of those rows are recomputed when
    ``out`` already has them."""
    for key in _SPARSE_KEYS:
        out[key][at] = sub[key]
    if "amplitude_db" in out:
        out["amplitude_db"][at] = amplitude_db(sub["amplitude_v"])
        out["duration_s"][at] = duration_s(sub["first"], sub["last"], fs)
        out["rise_time_s"][at] = rise_time_s(sub["first"], sub["peak"], fs)
        out["snr_db"][at] = snr_db(sub["amplitude_v"], out["rms_noise_v"][at])


def record_noise_rms(
    work: RecordWork, m: int, stop: np.ndarray, min_samples: int = 8
) -> np.ndarray:
    """RMS (V) of ``[0, stop)`` of each row of the block last given to :func:`record_features`.

    Uses the squares kept in ``work.sq``; rows with fewer than ``min_samples`` samples give NaN
    (as :func:`rms_v`, with the same sums).
    """
    n = work.n
    stop = np.minimum(np.asarray(stop, np.int64), n)
    out = np.full(m, np.nan)
    ok = np.flatnonzero(stop >= min_samples)
    if len(ok):
        idx = np.empty(2 * len(ok), np.int64)
        idx[0::2] = ok * n
        idx[1::2] = ok * n + stop[ok]
        out[ok] = np.sqrt(np.add.reduceat(work.sq, idx)[0::2] / stop[ok])
    return out


def noise_window_stop(
    start_sample: np.ndarray,
    length: np.ndarray,
    pretrigger: np.ndarray | int = 0,
    onset: np.ndarray | None = None,
) -> np.ndarray:
    """End (exclusive, samples in the record) of the pretrigger-noise window [0, stop).

    ``stop = min(pretrigger if > 0, floor(onset) if finite, first exceedance if any)``: the
    noise window never reaches into the burst.
    """
    stop = np.where(np.asarray(start_sample) >= 0, start_sample, length).astype(float)
    pre = np.broadcast_to(np.asarray(pretrigger, np.int64), stop.shape)
    stop = np.where(pre > 0, np.minimum(stop, pre), stop)
    if onset is not None:
        on = np.asarray(onset, float)
        stop = np.where(np.isfinite(on), np.minimum(stop, np.floor(on)), stop)
    return np.maximum(stop, 0).astype(np.int64)


def hit_features(
    data: np.ndarray,
    fs: float,
    threshold_v: float | np.ndarray,
    *,
    lengths: np.ndarray | None = None,
    onset: np.ndarray | None = None,
    pretrigger: int | np.ndarray = 0,
    hdt_s: float | None = None,
    pdt_s: float | None = None,
    interpolate: bool = False,
    clip_v: float | np.ndarray | None = None,
) -> pd.DataFrame:
    """Features of one hit per triggered record, vectorised over all records.

    Parameters
    ----------
    data : ndarray, shape (n_records, n_samples) or (n_samples,)
        Samples in volts; shorter records padded at the end (see ``lengths``).
    fs : float
        Sampling rate in Hz.
    threshold_v : float or ndarray
        Detection threshold in volts (scalar or one per record), > 0.
    lengths : ndarray of int, optional
        Valid samples per record (default: all).
    onset : ndarray of float, optional
        Picked onset per record (samples, NaN unknown); the noise window ends before it.
    pretrigger : int or ndarray
        Pretrigger samples (0 unknown); the noise window is [0, min(pretrigger, onset, start)).
    hdt_s, pdt_s : float, optional
        Hit definition time and peak definition time in seconds (None: whole record).
    interpolate : bool
        Refine the peak amplitude by band-limited interpolation (rise time stays on samples).
    clip_v : float or ndarray, optional
        Full-scale voltage for the ``clipped`` flag (else the plateau heuristic of `clipped`).

    Returns
    -------
    DataFrame
        One row per record: start_sample, end_sample, peak_sample (int, in the record; -1
        when no sample reaches the threshold), amplitude_v, amplitude_db, energy_eu,
        signal_strength_vs, duration_s, rise_time_s, counts, rms_noise_v, snr_db, clipped.
    """
    data = np.asarray(data, dtype=np.float64)
    if data.ndim == 1:
        data = data[None, :]
    if data.ndim != 2:
        raise ParameterError(f"data: expected 1-D or 2-D samples, got {data.ndim}-D")
    if not fs > 0:
        raise ParameterError(f"fs: must be > 0 Hz, got {fs}")
    thr = np.broadcast_to(np.asarray(threshold_v, float), (data.shape[0],))
    if not np.all(thr > 0):
        raise ParameterError("threshold_v: must be > 0 volts for every record")
    n_rec, n_smp = data.shape
    x = data.ravel()
    row0 = np.arange(n_rec, dtype=np.int64) * n_smp
    ln = np.full(n_rec, n_smp, np.int64) if lengths is None else np.asarray(lengths, np.int64)
    if np.any(ln > n_smp) or np.any(ln < 0):
        raise ParameterError(f"lengths: must lie in [0, {n_smp}] samples")
    hdt = np.inf if hdt_s is None else hdt_s * fs
    pdt = np.inf if pdt_s is None else pdt_s * fs
    if n_rec and n_smp and bool(np.all(ln == n_smp)):
        return _hit_features_dense(data, fs, thr, onset, pretrigger, hdt, pdt, interpolate,
                                   clip_v)
    f = segment_features(
        x,
        fs,
        thr,
        row0,
        row0 + ln,
        hdt_samples=hdt,
        pdt_samples=pdt,
        interpolate=interpolate,
        clip_v=clip_v,
    )
    s_rel = np.where(f["first"] >= 0, f["first"] - row0, -1)
    stop = noise_window_stop(s_rel, ln, pretrigger, onset)
    f["rms_noise_v"] = rms_v(x, row0, row0 + stop)
    f["snr_db"] = snr_db(f["amplitude_v"], f["rms_noise_v"])
    has = f["first"] >= 0
    out = {
        "start_sample": s_rel,
        "end_sample": np.where(has, f["last"] - row0, -1),
        "peak_sample": np.where(has, f["peak"] - row0, -1),
    }
    out.update({k: v for k, v in f.items() if k not in ("first", "last", "peak")})
    return pd.DataFrame(out)


def _hit_features_dense(
    data: np.ndarray,
    fs: float,
    thr: np.ndarray,
    onset: np.ndarray | None,
    pretrigger: int | np.ndarray,
    hdt: float,
    pdt: float,
    interpolate: bool,
    clip_v: float | np.ndarray | None,
) -> pd.DataFrame:
    """:func:`hit_features` of full-length records: :func:`record_features` block by block."""
    n_rec, n_smp = data.shape
    rows = max(1, min(n_rec, RECORD_BLOCK // n_smp))
    work = RecordWork(rows, n_smp)
    pre = np.broadcast_to(np.asarray(pretrigger, np.int64), (n_rec,))
    on = None if onset is None else np.broadcast_to(np.asarray(onset, float), (n_rec,))
    clip = None if clip_v is None else np.broadcast_to(np.asarray(clip_v, float), (n_rec,))
    parts = []
    for b0 in range(0, n_rec, rows):
        b1 = min(b0 + rows, n_rec)
        X = work.block(b1 - b0)
        X[...] = data[b0:b1]
        f = record_features(X, fs, thr[b0:b1], hdt_samples=hdt, pdt_samples=pdt,
                            interpolate=interpolate,
                            clip_v=None if clip is None else clip[b0:b1], work=work)
        stop = noise_window_stop(f["first"], np.full(b1 - b0, n_smp), pre[b0:b1],
                                 None if on is None else on[b0:b1])
        f["rms_noise_v"] = record_noise_rms(work, b1 - b0, stop)
        f["snr_db"] = snr_db(f["amplitude_v"], f["rms_noise_v"])
        parts.append(f)
    f = {k: np.concatenate([q[k] for q in parts]) for k in parts[0]}
    out = {"start_sample": f["first"], "end_sample": f["last"], "peak_sample": f["peak"]}
    for k in ("amplitude_v", "amplitude_db", "energy_eu", "signal_strength_vs", "duration_s",
              "rise_time_s", "counts", "rms_noise_v", "snr_db", "clipped"):
        out[k] = f[k]  # the column order of the flat path
    return pd.DataFrame(out)
