"""Burst waveforms, noise and quantisation, vectorised over records.

The burst (time t in seconds since the arrival, rise time T_r, decay time T_d, frequency f0)::

    g(t) = 0                                        t < 0
    g(t) = (t / T_r) cos(2 pi f0 (t - T_r))         0 <= t < T_r      (linear rise)
    g(t) = exp(-(t - T_r) / T_d) cos(2 pi f0 (t - T_r))    t >= T_r   (exponential decay)

The envelope peaks at t = T_r where a carrier crest sits, so max |g| = 1 exactly and the
continuous peak of ``A g`` is A: the truth's amplitude_v is the noise-free peak. The sampled
peak is lower: the crest falls between samples (up to 1 - cos(pi f0 / fs) = 1.1e-3 at
150 kHz / 10 MHz, 11 % at 1 MHz) on the rise slope (up to 0.5 / (T_r fs) = 2.5e-3 at 10 MHz);
:func:`sampled_peak` (the truth's peak_sampled_v) gives it exactly.

Speed: evaluating cos and exp per sample costs ~70 ns here; :func:`burst_matrix` instead
writes the decaying part as Re[exp(lambda k) C_r] with one complex template over the record
and one complex constant per record (lambda = -1/T_d + i omega, in samples), so a record row
costs a few multiply-adds per sample. Only the ~T_r fs samples of the rise are evaluated
directly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aekit.errors import ParameterError

__all__ = [
    "BurstShape",
    "burst",
    "burst_matrix",
    "event_window_noise",
    "quantize",
    "record_noise",
    "sampled_peak",
    "trigger_scan",
]

INT16_MAX = 32767


@dataclass(frozen=True)
class BurstShape:
    """Burst parameters in seconds and Hz, with the per-sample values the kernels use."""

    f0_hz: float
    rise_s: float
    decay_s: float
    fs: float

    def __post_init__(self) -> None:
        if not self.fs > 0:
            raise ParameterError(f"fs: must be > 0 Hz, got {self.fs}")
        if not 0 < self.f0_hz < self.fs / 2:
            raise ParameterError(
                f"f0_hz: must be in (0, fs/2) = (0, {self.fs / 2:g}) Hz, got {self.f0_hz}"
            )
        if not self.rise_s * self.fs >= 1:
            raise ParameterError(
                f"rise_s: must span at least one sample (>= {1 / self.fs:g} s), got {self.rise_s}"
            )
        if not self.decay_s * self.fs >= 1:
            raise ParameterError(
                f"decay_s: must span at least one sample (>= {1 / self.fs:g} s), got {self.decay_s}"
            )

    @property
    def rise(self) -> float:
        """Rise time in samples."""
        return self.rise_s * self.fs

    @property
    def decay(self) -> float:
        """Decay time constant in samples."""
        return self.decay_s * self.fs

    @property
    def omega(self) -> float:
        """Angular frequency in radians per sample."""
        return 2.0 * np.pi * self.f0_hz / self.fs

    @property
    def trigger_window(self) -> int:
        """Samples after floor(arrival) searched for the trigger: the rise plus one period."""
        return int(np.ceil(self.rise)) + int(np.ceil(self.fs / self.f0_hz)) + 2

    def support(self, dynamic_range: float) -> int:
        """Samples after the arrival until the envelope falls below 1 / dynamic_range."""
        return int(np.ceil(self.rise + self.decay * np.log(max(dynamic_range, 1.0)))) + 1


def burst(t: np.ndarray, shape: BurstShape, dtype: type = np.float64) -> np.ndarray:
    """Normalised burst g at times ``t`` in samples since the arrival (any shape).

    ``dtype=np.float32`` is ~3.5x faster (SIMD cos/exp) with errors below 1e-5 of the peak
    over 4000 samples (phase rounding), under a count (>= 3e-5 of the largest peak); it is
    what the renderer uses. float64 is the reference.
    """
    t = np.asarray(t, dtype=dtype)
    r, d = dtype(shape.rise), dtype(shape.decay)
    x = t - r
    carrier = np.cos(dtype(shape.omega) * x)
    env = np.exp(np.maximum(x, 0) * (-1 / d))  # decay part; the rise part is set below
    rise = t < r
    env[rise] = np.maximum(t[rise], 0) / r
    return env * carrier


def sampled_peak(frac: np.ndarray, shape: BurstShape) -> np.ndarray:
    """max_k |g(k - frac)| over integer k: the noise-free peak on the sample grid (float64).

    The sample nearest the crest at t = T_r has |g| >= LB = cos(omega/2) min(1 - 0.5/T_r,
    exp(-0.5/T_d)) (samples); every sample with a smaller envelope than LB can be skipped,
    which leaves t in [T_r (1 - (1 - LB)), T_r - T_d ln LB] (a few samples at 10 MHz, ~17 at
    1 MHz where the crests of the other polarity compete).
    """
    r, d, w = shape.rise, shape.decay, shape.omega
    lb = np.cos(w / 2) * min(1 - 0.5 / r, np.exp(-0.5 / d))
    lo, hi = r * lb, r - d * np.log(lb)
    frac = np.asarray(frac, dtype=float).ravel()
    k = np.arange(int(np.floor(lo)) - 1, int(np.ceil(hi + 1)) + 2)
    return np.abs(burst(k[None, :] - frac[:, None], shape)).max(axis=1)


def burst_matrix(offsets: np.ndarray, n_samples: int, shape: BurstShape) -> np.ndarray:
    """Rows ``g(k - offset_r)`` for k = 0 .. n_samples-1 (float32, shape (n, n_samples)).

    Parameters
    ----------
    offsets : ndarray, shape (n,)
        Arrival of each record's burst in samples from the record's first sample (float,
        may be negative or beyond the record).
    n_samples : int
        Record length in samples.
    shape : BurstShape
    """
    a = np.asarray(offsets, dtype=float)
    n = a.size
    out = np.zeros((n, n_samples), dtype=np.float32)
    if n == 0 or n_samples == 0:
        return out
    r, d = shape.rise, shape.decay
    lam = complex(-1.0 / d, shape.omega)
    # column blocks keep exp(lambda (k - k0)) within float32 range for long records
    width = int(min(n_samples, max(64, np.floor(30.0 * d))))
    k = np.arange(n_samples, dtype=float)
    start_decay = a + r  # first time (samples) of the decaying part
    for k0 in range(0, n_samples, width):
        k1 = min(k0 + width, n_samples)
        tmpl = np.exp(lam * (k[k0:k1] - k0))  # complex template of the block
        expo = -lam * (start_decay - k0)  # C_r = exp(-lambda (a + r - k0))
        live = (start_decay < k1) & (expo.real < 60.0)
        c = np.zeros(n, dtype=complex)
        c[live] = np.exp(expo[live])
        block = out[:, k0:k1]
        np.multiply(c.real[:, None].astype(np.float32), tmpl.real.astype(np.float32), out=block)
        block -= c.imag[:, None].astype(np.float32) * tmpl.imag.astype(np.float32)
        # zero what lies before the decaying part (the rise is written below)
        block[k[None, k0:k1] < start_decay[:, None]] = 0.0
    # the rise (and the first decay samples) evaluated directly on a narrow window
    w = int(np.ceil(r)) + 2
    first = np.ceil(a).astype(np.int64)
    cols = first[:, None] + np.arange(w)[None, :]
    ok = (cols >= 0) & (cols < n_samples)
    rows = np.broadcast_to(np.arange(n)[:, None], cols.shape)
    vals = burst(cols - a[:, None], shape, np.float32)
    out[rows[ok], cols[ok]] = vals[ok]
    return out


def trigger_scan(
    frac: np.ndarray,
    amp_counts: np.ndarray,
    noise: np.ndarray,
    sigma_counts: float,
    threshold_counts: int,
    shape: BurstShape,
) -> np.ndarray:
    """The recorder's trigger: first sample where the quantised noisy burst reaches the threshold.

    Parameters
    ----------
    frac : ndarray, shape (n,)
        Fractional part of each arrival in samples, in [0, 1).
    amp_counts : ndarray, shape (n,)
        Peak amplitudes in counts (volts / LSB).
    noise : ndarray, shape (n, shape.trigger_window)
        Standard normal noise on the window samples floor(arrival) + 0 .. w-1.
    sigma_counts : float
        Noise rms in counts.
    threshold_counts : int
        Threshold in counts; a sample triggers when round(|v| / LSB) >= it.

    Returns
    -------
    ndarray of int64
        Offset j of the trigger sample from floor(arrival), or -1 where the window never
        reaches the threshold (the channel does not trigger).
    """
    w = shape.trigger_window
    g = burst(np.arange(w)[None, :] - np.asarray(frac, float)[:, None], shape, np.float32)
    v = g * np.asarray(amp_counts, np.float32)[:, None] + noise * np.float32(sigma_counts)
    hit = np.abs(np.rint(v)) >= threshold_counts
    idx = np.argmax(hit, axis=1).astype(np.int64)
    idx[~hit.any(axis=1)] = -1
    return idx


def record_noise(entropy: int, keys: np.ndarray, n_samples: int) -> np.ndarray:
    """Standard normal noise (float32, shape (len(keys), n_samples)), one stream per key row.

    Each row comes from its own Generator seeded by ``SeedSequence(entropy, spawn_key=key)``,
    so a record's noise depends only on the seed and its key (event, channel), never on how
    records are grouped into chunks or files.
    """
    keys = np.asarray(keys, dtype=np.int64)
    out = np.empty((keys.shape[0], n_samples), dtype=np.float32)
    for i, key in enumerate(keys.tolist()):  # one generator per record: seconds for 1e5 records
        gen = np.random.Generator(np.random.PCG64(np.random.SeedSequence(entropy, spawn_key=key)))
        gen.standard_normal(n_samples, dtype=np.float32, out=out[i])
    return out


def event_window_noise(entropy: int, events: np.ndarray, n_channels: int, w: int) -> np.ndarray:
    """Standard normal noise of the trigger windows, shape (len(events), n_channels, w).

    Event i's windows come from SeedSequence(entropy, spawn_key=(2, i)), all channels in
    table order, so the trigger decision of a channel does not depend on the other channels
    or on the grouping into files.
    """
    ev = np.asarray(events, dtype=np.int64)
    out = np.empty((ev.size, n_channels, w), dtype=np.float32)
    for k, e in enumerate(ev.tolist()):  # one generator per event
        seq = np.random.SeedSequence(entropy, spawn_key=(2, e))
        np.random.Generator(np.random.PCG64(seq)).standard_normal(
            (n_channels, w), dtype=np.float32, out=out[k]
        )
    return out


def quantize(volts_over_lsb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Round to int16 counts (in place on the float input); return (counts, clipped per row)."""
    x = volts_over_lsb
    np.rint(x, out=x)
    clipped = (np.abs(x) > INT16_MAX).any(axis=-1)
    np.clip(x, -INT16_MAX - 1, INT16_MAX, out=x)
    return x.astype(np.int16), clipped
