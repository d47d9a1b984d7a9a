"""Hardware-style threshold crossing: first sample with |x| >= threshold."""

from __future__ import annotations

import numpy as np

from aekit.errors import ParameterError
from aekit.pickers._common import bad_rows, first_crossing, log_quality, windows


def noise_sigma(x: np.ndarray, noise_samples: int) -> np.ndarray:
    """Robust noise rms per record: 1.4826 MAD of the first ``noise_samples`` samples.

    The median absolute deviation ignores a burst occupying a minority of the window.
    """
    head = x[:, :noise_samples]
    med = np.median(head, axis=1, keepdims=True)
    return 1.4826 * np.median(np.abs(head - med), axis=1)


def quiet_sigma(x: np.ndarray, blocks: int = 16) -> np.ndarray:
    """Noise rms per record from its quiet part: the 25th percentile of 16 block rms values.

    Works wherever the burst leaves at least a quarter of the record quiet, whether the
    quiet part is before (pretrigger) or after it (decay); biased low by ~5 % for 256-sample
    blocks of white noise.
    """
    m, n = x.shape
    bl = n // blocks
    xb = x[:, : bl * blocks].reshape(m, blocks, bl)
    xb = xb - xb.mean(axis=2, keepdims=True)
    rms = np.sqrt(np.einsum("ijk,ijk->ij", xb, xb) / bl)
    return np.percentile(rms, 25, axis=1)


def threshold_pick(
    x: np.ndarray,
    fs: float,
    *,
    threshold: float | None = None,
    k_sigma: float = 5.0,
    noise_samples: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """First crossing of |x| over a threshold, linearly interpolated to a sub-sample onset.

    Parameters
    ----------
    x : ndarray (records, samples)
    fs : float
        Sampling rate, Hz (unused; the onset is in samples).
    threshold : float, optional
        Absolute threshold in the data's units (V). Default: ``k_sigma`` times the robust noise
        rms of the first ``noise_samples`` samples.
    k_sigma : float
        Threshold in noise sigmas when ``threshold`` is not given.
    noise_samples : int, optional
        Noise window at the start of the record, samples (robust MAD there). Default: the quiet
        part of the record wherever it is (:func:`quiet_sigma`).

    Returns
    -------
    onset, quality : ndarray
        Onset in samples (NaN: never crossed, or crossed without a quiet stretch of
        min(256, n / 16) samples (rms under half the threshold) before it);
        quality rises from 0 at a peak equal to the threshold to 1 at ten times it.

    Notes
    -----
    Late by a detection delay that grows as the SNR falls (the signal must grow to the level).
    """
    n = x.shape[1]
    if threshold is not None:
        if not (np.isfinite(threshold) and threshold > 0):
            raise ParameterError(f"threshold: expected > 0, got {threshold!r}")
        thr = np.full(x.shape[0], float(threshold))
    else:
        if not (np.isfinite(k_sigma) and k_sigma > 0):
            raise ParameterError(f"k_sigma: expected > 0, got {k_sigma!r}")
        if noise_samples is None:
            thr = k_sigma * quiet_sigma(x)
        else:
            ns = int(noise_samples)
            if not 8 <= ns <= n:
                raise ParameterError(f"noise_samples: expected 8 .. {n}, got {noise_samples!r}")
            thr = k_sigma * noise_sigma(x, ns)
    a = np.abs(x)
    onset = first_crossing(a, thr)
    # the crossing must follow a quiet stretch: otherwise the burst began before the record
    guard = min(256, n // 16)
    i = np.nan_to_num(np.floor(onset), nan=0).astype(np.int64)
    pre = windows(x, np.maximum(i - guard, 0), guard)
    pre_rms = np.sqrt(np.mean((pre - pre.mean(axis=1, keepdims=True)) ** 2, axis=1))
    quiet = (i >= guard) & (pre_rms <= 0.5 * thr)
    onset[~(thr > 0) | ~quiet | bad_rows(x)] = np.nan
    quality = np.where(np.isnan(onset), 0.0, log_quality(a.max(axis=1) / thr, 1.0, 10.0))
    return onset, quality
