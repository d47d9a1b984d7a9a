"""Synthetic AE bursts with known fractional onsets (the spec's picker set-up)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike

from aekit.errors import ParameterError

__all__ = ["burst_shape", "synthetic_burst"]


@lru_cache(maxsize=64)
def _peak(f0: float, tau: float, rise: float) -> float:
    """Maximum of |envelope * sin| of the unit burst, found on a dense grid (1/400 period)."""
    t = np.arange(0.0, 5.0 * (tau + rise) + 2.0 / f0, 1.0 / (400.0 * f0))
    return float(np.max(np.abs(_envelope(t, tau, rise) * np.sin(2.0 * np.pi * f0 * t))))


def _envelope(t: np.ndarray, tau: float, rise: float) -> np.ndarray:
    env = np.exp(-t / tau)
    if rise > 0:
        env = env * -np.expm1(-t / rise)
    return env


RISE_KINDS = ("exponential", "linear")


def burst_shape(
    t: ArrayLike, f0: float = 150e3, tau: float = 100e-6, rise: float = 0.0,
    rise_kind: str = "exponential",
) -> np.ndarray:
    """Noise-free burst of unit peak amplitude at times ``t`` (s) after the onset (0 before).

    ``rise_kind="exponential"`` (the spec's set-up): ``s(t) = env(t) sin(2 pi f0 t) / peak``
    with ``env = exp(-t / tau)`` (times ``1 - exp(-t / rise)`` when ``rise > 0``).
    ``rise_kind="linear"`` (the bursts of :func:`aekit.synthesize`): a linear rise over
    ``rise`` s to a carrier crest, then the exponential decay,
    ``s(t) = min(t / rise, exp(-(t - rise) / tau)) cos(2 pi f0 (t - rise))`` (peak 1 at t = rise).
    """
    if rise_kind not in RISE_KINDS:
        raise ParameterError(f"rise_kind: expected one of {', '.join(RISE_KINDS)}, "
                             f"got {rise_kind!r}")
    t = np.asarray(t, dtype=np.float64)
    tp = np.maximum(t, 0.0)
    if rise_kind == "linear":
        x = tp - rise
        ramp = tp / rise if rise > 0 else np.ones_like(tp)  # (only used where x < 0)
        env = np.where(x < 0, ramp, np.exp(-np.maximum(x, 0.0) / tau))
        s = env * np.cos(2.0 * np.pi * f0 * x)
    else:
        s = _envelope(tp, tau, rise) * np.sin(2.0 * np.pi * f0 * tp) / _peak(f0, tau, rise)
    return np.where(t > 0, s, 0.0)


def synthetic_burst(
    n: int,
    fs: float,
    onset: float | ArrayLike,
    snr_db: float | ArrayLike | None,
    rng: np.random.Generator | int | None,
    f0: float = 150e3,
    tau: float = 100e-6,
    rise: float = 0.0,
    *,
    amplitude: float = 1.0,
    rise_kind: str = "exponential",
) -> np.ndarray:
    """Records holding one decaying burst in white Gaussian noise.

    Parameters
    ----------
    n : int
        Samples per record.
    fs : float
        Sampling rate, Hz.
    onset : float or array of float
        Onset in (fractional) samples from the first sample; an array gives one record per value.
    snr_db : float, array or None
        ``20 log10(peak / noise rms)``, dB; None or inf for no noise.
    rng : numpy Generator, int seed or None
    f0 : float
        Carrier frequency, Hz.
    tau : float
        Decay time constant of the envelope, s.
    rise : float
        Rise time constant (exponential) or duration (linear), s (0: abrupt envelope, the spec
        set-up).
    amplitude : float
        Peak amplitude of the noise-free burst (V).
    rise_kind : {"exponential", "linear"}
        Shape of the rise (see :func:`burst_shape`; "linear" is the synthesizer's burst).

    Returns
    -------
    ndarray
        float64, shape (n,) for a scalar onset, else (len(onset), n); volts.
    """
    if int(n) != n or n < 2:
        raise ParameterError(f"n: expected an integer >= 2, got {n!r}")
    if not fs > 0:
        raise ParameterError(f"fs: expected > 0 Hz, got {fs!r}")
    if not (f0 > 0 and tau > 0 and rise >= 0):
        raise ParameterError(f"f0, tau, rise: expected f0 > 0, tau > 0, rise >= 0, got "
                             f"{f0!r}, {tau!r}, {rise!r}")
    scalar = np.ndim(onset) == 0
    on = np.atleast_1d(np.asarray(onset, dtype=np.float64))
    rng = np.random.default_rng(rng)
    t = (np.arange(int(n), dtype=np.float64)[None, :] - on[:, None]) / fs
    x = amplitude * burst_shape(t, f0, tau, rise, rise_kind)
    if snr_db is not None:
        snr = np.broadcast_to(np.asarray(snr_db, dtype=np.float64), on.shape)
        sigma = np.where(np.isfinite(snr), amplitude * 10.0 ** (-snr / 20.0), 0.0)
        x = x + sigma[:, None] * rng.standard_normal(x.shape)
    return x[0] if scalar else x
