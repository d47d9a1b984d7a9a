"""Two-step picker after Kurz, Grosse & Reinhardt (2005): band-pass, detect, windowed AIC, correct.

1. Causal band-pass (Butterworth, default 50-400 kHz, one pole pair per edge): removes most of the
   white noise outside the AE band (about 11 dB at fs = 10 MHz) without putting anything ahead
   of the onset (a zero-phase filter would ring before it and pull picks early).
2. Fast detector: energy ratio of the filtered record on blocks of samples (one pass over the
   data, then a ratio on the short block sequence). The first block where the ratio reaches
   sqrt(min_ratio x record peak), then its maximum within L, locates the first arrival to a
   block (not the loudest arrival: a weak first wave may precede a strong one).
   (A cheaper boxcar-and-difference band-pass for this step was tried and rejected: it gains
   only ~8 dB against 11 dB and raised the false-pick rate on noise from 0.2 % to 17 %.)
3. Windowed AIC (Maeda, cumulative sums) on the filtered samples around the detection, with a
   parabola through the minimum for a sub-sample onset.
4. Calibrated delay correction: the causal filter delays the onset and the AIC sees the filtered
   burst only once it emerges from the noise, so the raw pick is late by a delay that depends on
   the SNR. The delay is calibrated by running steps 1-3 on noise-free-to-noisy synthetic
   reference bursts (:func:`aekit.pickers.synthetic_burst`, 150 kHz, tau 100 us unless ``burst``
   says otherwise) and interpolated at the record's SNR measured after filtering. It is exact for
   bursts of the calibrated shape; for other shapes pass ``burst=dict(f0=..., tau=..., rise=...)``
   or ``correction="constant"`` (the high-SNR delay only).
5. Quality checks: no detection above ``min_ratio``, an AIC minimum on the window edge, too little
   noise before the pick or a filtered SNR under ``min_snr_db`` give NaN.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from aekit.errors import ParameterError
from aekit.pickers._common import (
    aic_curve,
    clip,
    log_quality,
    nan_to_num,
    parabolic,
    samples,
    windows,
)

_CAL_SNR_DB = np.arange(-3.0, 61.0, 3.0)  # raw SNR grid of the calibration (dB)
_CAL_RECORDS = 64
_LEAD, _TAIL = 0.5, 0.25  # AIC window around the detection, in units of L
_CAL_SEED = 20050538  # fixed: the calibration is part of the method, not of the data


@lru_cache(maxsize=32)
def _filter(fs: float, lo: float, hi: float, order: int) -> tuple[np.ndarray, np.ndarray]:
    """Butterworth band-pass coefficients (b, a)."""
    from scipy import signal

    if not (0 < lo < hi):
        raise ParameterError(f"band: expected 0 < low < high Hz, got ({lo}, {hi})")
    if hi >= 0.5 * fs:
        raise ParameterError(f"band: high edge {hi} Hz is not below Nyquist ({0.5 * fs} Hz)")
    b, a = signal.butter(order, (lo, hi), btype="band", fs=fs)
    return b, a


def _window_aic(
    y: np.ndarray, start: np.ndarray, width: int, e: int
) -> tuple[np.ndarray, np.ndarray]:
    """AIC onset in y[start : start + width] (start clipped into the record), window-edge flag."""
    n = y.shape[1]
    start = clip(start, 0, n - width)
    # start is inside the record: rows of a strided view, no index array and no clipping
    # all windows of each row as a strided view (sliding_window_view without its checks)
    s0, s1 = y.strides
    view = np.lib.stride_tricks.as_strided(y, (y.shape[0], n - width + 1, width), (s0, s1, s1),
                                           writeable=False)
    curve = aic_curve(view[np.arange(y.shape[0]), start])
    search = curve.copy(order="K")  # keep aic_curve's (Fortran) layout: no transposing copy
    search[:, : e - 1] = np.inf
    search[:, width - 1 - e :] = np.inf
    j = np.argmin(search, axis=1)
    at_edge = (j <= e - 1) | (j >= width - 2 - e)
    return start + j + 1 + parabolic(curve, j), at_edge


def _stages(
    x: np.ndarray, fs: float, lo: float, hi: float, order: int, L: int, block: int,
    min_ratio: float = 4.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Steps 1-3: uncorrected onset, detector peak ratio, band SNR (dB), edge flag, bad rows."""
    from scipy import signal

    m, n = x.shape
    b, a = _filter(fs, lo, hi, order)
    # step 1: causal band-pass of the whole record (C loop in scipy; the dominant cost)
    y = signal.lfilter(b, a, x, axis=1)
    # step 2: block energies (one pass), energy ratio over Lb blocks on the short sequence
    nb = n // block
    yb = y[:, : nb * block].reshape(m, nb, block)
    cb = np.zeros((m, nb + 1))
    np.cumsum(np.einsum("ijk,ijk->ij", yb, yb), axis=1, out=cb[:, 1:])
    bad = ~np.isfinite(cb[:, -1]) | ~(cb[:, -1] > 0)  # NaN/inf samples, or no variation
    cb[bad] = np.arange(nb + 1)[None, :]  # harmless values; these rows are rejected at the end
    Lb = max(L // block, 1)
    kb = np.arange(Lb, nb - Lb + 1)
    after = cb[:, kb + Lb] - cb[:, kb]
    before = cb[:, kb] - cb[:, kb - Lb]
    floor = 1e-12 * cb[:, -1:] / nb + 1e-300
    ratio = after / (before + floor)
    # first arrival, not the loudest one: the first block where the ratio reaches the geometric
    # middle (in dB) between min_ratio and the record's peak, then the peak within L after it
    # (a weak first wave followed by a strong one, as in pencil-lead breaks on plates)
    level = np.sqrt(np.maximum(ratio.max(axis=1), 1.0) * min_ratio)[:, None]
    jfirst = np.argmax(ratio >= level, axis=1)
    jb = jfirst + np.argmax(windows(ratio, jfirst, Lb + 1), axis=1)
    jb = np.minimum(jb, ratio.shape[1] - 1)
    rows = np.arange(m)
    peak = ratio[rows, jb]
    coarse = kb[jb] * block
    # step 3: AIC on the band-passed samples in [coarse - L/2, coarse + L/4 + 2 block) (the
    # energy ratio peaks a little early, where the 'after' window is all burst)
    lead = max(int(_LEAD * L), 12) + block
    width = lead + max(int(_TAIL * L), 8) + 2 * block
    e = max(3, L // 50)
    onset, at_edge = _window_aic(y, coarse - lead, width, e)
    # a minimum on the window edge means the detection was off: one retry centred there
    redo = np.nonzero(at_edge & ~bad)[0]
    if redo.size:
        o2, e2 = _window_aic(y[redo], np.floor(onset[redo]).astype(np.int64) - width // 2,
                             width, e)
        onset[redo], at_edge[redo] = o2, e2
    # a detector peak on the first or last position may lie beyond the record; the AIC
    # minimum must be interior and leave a full window L after it in the record
    edge = at_edge | (jb == 0) | (jb == len(kb) - 1) | (onset + L > n)
    # band SNR (energy): mean block energy in the L after the pick over that before it
    i0 = np.floor(onset).astype(np.int64)
    nbefore = clip(i0 // block - 1, 0, nb)
    nafter = clip(i0 // block + 1 + Lb, 0, nb)
    noise = cb[rows, nbefore] / np.maximum(nbefore, 1)
    sig = (cb[rows, nafter] - cb[rows, np.maximum(nafter - Lb, 0)]) / Lb
    with np.errstate(divide="ignore", invalid="ignore"):
        snr = 10.0 * np.log10(sig / noise)
    snr = np.where((nbefore * block >= L) & (nafter - Lb > nbefore), snr, np.nan)
    return onset, peak, snr, edge, bad


@lru_cache(maxsize=32)
def _calibration(
    fs: float, lo: float, hi: float, order: int, L: int, block: int,
    f0: float, tau: float, rise: float, rise_kind: str = "exponential",
) -> tuple[np.ndarray, np.ndarray]:
    """Delay (samples) against filtered SNR (dB) for the reference burst, monotone in SNR."""
    from aekit.pickers.synthetic import synthetic_burst

    rng = np.random.default_rng(_CAL_SEED)
    n = 8 * L + 4 * block
    snr_f, delay = [], []
    for snr in _CAL_SNR_DB:
        on = n / 2 + rng.uniform(0.0, 1.0, _CAL_RECORDS)
        x = synthetic_burst(n, fs, on, snr, rng, f0=f0, tau=tau, rise=rise,
                            rise_kind=rise_kind)
        p, _, s, edge, _bad = _stages(x, fs, lo, hi, order, L, block)
        ok = ~edge & np.isfinite(s) & np.isfinite(p) & (np.abs(p - on) < L)
        if ok.sum() < _CAL_RECORDS // 2:
            continue
        snr_f.append(np.median(s[ok]))
        delay.append(np.median((p - on)[ok]))
    if len(snr_f) < 2:
        raise ParameterError("burst: the two-step calibration failed for this burst shape and band")
    s_arr, d_arr = np.asarray(snr_f), np.asarray(delay)
    order_ = np.argsort(s_arr)
    s_arr, d_arr = s_arr[order_], d_arr[order_]
    if d_arr.size >= 3:  # a running median of three against calibration noise
        mid = np.median(np.stack([d_arr[:-2], d_arr[1:-1], d_arr[2:]]), axis=0)
        d_arr = np.concatenate([d_arr[:1], mid, d_arr[-1:]])
    return s_arr, d_arr


def two_step_pick(
    x: np.ndarray,
    fs: float,
    *,
    band: tuple[float, float] = (50e3, 400e3),
    order: int = 1,
    window_s: float = 40e-6,
    block_s: float | None = None,
    min_ratio: float = 4.0,
    min_snr_db: float = 3.0,
    correction: str = "calibrated",
    burst: dict | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Two-step onset (Kurz et al. 2005 style); see the module docstring for the steps.

    Parameters
    ----------
    band : (float, float)
        Band-pass edges, Hz.
    order : int
        Butterworth order per edge (1: the onset stays sharp; higher orders delay and smear it).
    window_s : float
        Detector window and AIC window scale L, s (default 40 us = 400 samples at 10 MHz;
        at least 32 samples).
    block_s : float, optional
        Block length of the detector, s (default L / 12).
    min_ratio : float
        Minimum detector energy ratio; filtered white noise reaches ~3.5 (99th percentile).
    min_snr_db : float
        Minimum filtered SNR (mean power in the window L after the pick over the mean noise
        power before it), dB.
    correction : {"calibrated", "constant", "none"}
        Delay correction: SNR-dependent calibrated delay, its high-SNR value only, or none.
    burst : dict, optional
        Reference burst for the calibration: keys f0 (Hz), tau (s), rise (s) and rise_kind
        ("exponential", the default, or "linear": the bursts of ``aekit.synthesize``).

    Returns
    -------
    onset, quality : ndarray
        Sub-sample onset (NaN when rejected); quality from the detector ratio (0 at
        ``min_ratio``, 1 at 100 times it) scaled down when the filtered SNR is within 6 dB of
        ``min_snr_db``.
    """
    lo, hi = (float(v) for v in band)
    if int(order) != order or not 1 <= order <= 8:
        raise ParameterError(f"order: expected an integer 1 .. 8, got {order!r}")
    if correction not in ("calibrated", "constant", "none"):
        raise ParameterError(
            f"correction: expected calibrated, constant or none, got {correction!r}"
        )
    if not (np.isfinite(min_ratio) and min_ratio > 1):
        raise ParameterError(f"min_ratio: expected > 1, got {min_ratio!r}")
    n = x.shape[1]
    L = samples(window_s, fs, "window_s", minimum=32)
    block = (max(L // 12, 1) if block_s is None
             else samples(block_s, fs, "block_s", minimum=1))
    if block > L:
        raise ParameterError(f"block_s: must not exceed window_s ({block} > {L} samples)")
    if 3 * L + 2 * block > n:
        raise ParameterError(
            f"window_s: {L} samples needs records of >= {3 * L + 2 * block} samples, got {n}"
        )
    onset, peak, snr, edge, bad_x = _stages(x, fs, lo, hi, int(order), L, block, min_ratio)
    if correction != "none":
        shape = {"f0": 150e3, "tau": 100e-6, "rise": 0.0, **(burst or {})}
        unknown = set(shape) - {"f0", "tau", "rise", "rise_kind"}
        if unknown:
            raise ParameterError(
                f"burst: unknown keys {sorted(unknown)} (use f0, tau, rise, rise_kind)")
        # an unknown rise_kind is refused by the calibration's synthetic_burst
        cs, cd = _calibration(fs, lo, hi, int(order), L, block,
                              float(shape["f0"]), float(shape["tau"]), float(shape["rise"]),
                              str(shape.get("rise_kind", "exponential")))
        if correction == "constant":
            onset = onset - cd[-1]
        else:
            onset = onset - np.interp(nan_to_num(snr, nan=cs[0]), cs, cd)
    bad = edge | ~(peak >= min_ratio) | ~(snr >= min_snr_db) | bad_x
    onset = np.where(bad, np.nan, onset)
    q = log_quality(peak / min_ratio, 1.0, 100.0) * clip((snr - min_snr_db) / 6.0, 0.0, 1.0)
    quality = np.where(bad, 0.0, nan_to_num(q))
    return onset, quality
