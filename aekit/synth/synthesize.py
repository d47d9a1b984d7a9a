"""The driver: a model catalog becomes recorder files plus the ground truth.

Conventions (also in docs/synth.md):

- Volt scale and SNR: a unit source (amp_src = 1) at ``ref_distance_m`` (default 70 mm, the
  cylinder radius) has the peak ``ref_amplitude_v`` (default 100 uV = 40 dB_AE) at a sensor.
  ``snr_db`` is the SNR of that reference: the white noise rms is
  ``ref_amplitude_v / 10**(snr_db / 20)`` (10 uV at the default 20 dB). The truth's snr_db
  per (event, channel) is 20 log10(amplitude_v / noise rms), the spec's peak / noise-rms SNR.
- Recorder threshold: ``threshold_db`` in dB_AE (re 1 uV at the sensor) or, by default,
  ``threshold_sigma`` (5) noise rms, rounded to the count grid. A channel is recorded when its
  noise-free peak amplitude reaches the threshold (truth column ``recorded``); its trigger
  sample is the first sample where the noise-free burst reaches the threshold, and the record
  starts ``pretrigger_samples`` before it (fewer if that would be before the acquisition
  start at sample 0).
- Time: the acquisition starts at 0 ns. Source time = round(time_s * 1e9) ns; arrival_ns =
  source + round(r / v * 1e9). Sample k of the acquisition is at k * 1e9 / fs ns; records
  start on that grid. The .tradb Time of a record is its trigger instant (Vallen's and
  vallenae's convention: the time of sample ``pretrigger``), trigger sample * 1e7 / fs ticks,
  exactly; aekit.read maps it back to start_ns = trigger - pretrigger samples.
- Randomness: one seed; the noise of the record (event i, channel c) comes from
  SeedSequence(entropy, spawn_key=(0, i, c)) with i the event's rank in time order, and the
  noise of chunk k of channel c of a continuous stream from spawn_key=(1, k, c). Splitting the
  run into files does not change a sample.
- Overlapping events superpose: each record (and each continuous chunk) holds every burst
  of its channel that reaches into it, also from events below the threshold.
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from aekit.errors import InputError, OutputError, ParameterError
from aekit.synth import budget
from aekit.synth.geometry import sensor_table
from aekit.synth.propagation import amplitudes_v, distances_m, travel_ns
from aekit.synth.waveforms import (
    INT16_MAX,
    BurstShape,
    burst_matrix,
    event_window_noise,
    quantize,
    record_noise,
    sampled_peak,
    trigger_scan,
)

__all__ = ["CATALOG_REQUIRED", "TRUTH_COLUMNS", "synthesize"]

log = logging.getLogger("aekit.synth")

CATALOG_REQUIRED = ("event_id", "time_s", "amp_src", "x_m", "y_m", "z_m")
TRUTH_COLUMNS = (
    "event_id", "channel", "arrival_ns", "arrival_s", "amplitude_v", "distance_m", "snr_db", "file",
)
_CATALOG_EXTRA = ("eps", "s", "line_id")
CHUNK_SAMPLES = 1 << 23  # samples rendered at once (~32 MB of float32)
MAX_RECORD_SAMPLES = 1 << 22
MAX_TIME_S = 1e9  # catalog times beyond this (31 years) are corrupt; int64 ns ends at 9.2e9 s
MAX_TRUTH_ROWS = 10_000_000  # ~2 GB of truth table and working arrays
TAIL_FRACTION_OF_SIGMA = 0.05  # bursts are followed until they fall below 0.05 noise rms


def _load_catalog(catalog: pd.DataFrame | str | os.PathLike[str]) -> tuple[pd.DataFrame, dict]:
    if isinstance(catalog, (str, os.PathLike)):
        from aekit.tables import read_table

        df = read_table(catalog, columns=CATALOG_REQUIRED)
        name = str(catalog)
    elif isinstance(catalog, pd.DataFrame):
        df, name = catalog, "catalog"
        missing = [c for c in CATALOG_REQUIRED if c not in df.columns]
        if missing:
            raise InputError(f"{name}: missing column(s) {', '.join(missing)}")
    else:
        raise ParameterError(f"catalog: expected a DataFrame or a table path, got {type(catalog)}")
    meta = dict(df.attrs.get("metadata", {}) or {})
    if len(df) == 0:
        raise InputError(f"{name}: the catalog has no events")
    for col in ("time_s", "amp_src", "x_m", "y_m", "z_m"):
        v = pd.to_numeric(df[col], errors="coerce").to_numpy(dtype=float)
        if not np.all(np.isfinite(v)):
            raise InputError(f"{name}: column {col} has missing or non-finite values")
    if (df["amp_src"].to_numpy(float) <= 0).any():
        raise InputError(f"{name}: amp_src must be > 0")
    if (df["time_s"].to_numpy(float) < 0).any():
        raise InputError(f"{name}: time_s must be >= 0 (seconds since the acquisition start)")
    if (df["time_s"].to_numpy(float) > MAX_TIME_S).any():
        # int64 ns overflow beyond 9.2e9 s (found by fault tests: an IndexError escaped at
        # 1e12 s); no loading test lasts decades
        raise InputError(f"{name}: time_s above {MAX_TIME_S:.0e} s (int64 ns / sample overflow)")
    keep = [c for c in (*CATALOG_REQUIRED, *_CATALOG_EXTRA) if c in df.columns]
    out = df.loc[:, keep].sort_values("time_s", kind="stable", ignore_index=True)
    return out, meta


def _check_int(name: str, value: Any, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ParameterError(f"{name}: expected an integer, got {value!r}")
    if not lo <= int(value) <= hi:
        raise ParameterError(f"{name}: must be in {lo}..{hi}, got {value}")
    return int(value)


def _arrival_samples(arrival_ns: np.ndarray, fs: int) -> tuple[np.ndarray, np.ndarray]:
    """Integer sample floor(arrival * fs) and fraction in [0, 1), without int64 overflow."""
    q, rem = np.divmod(arrival_ns, 1_000_000_000)
    num = rem * fs  # < 1e9 * fs: fits int64 for fs < 9e9
    return q * fs + num // 1_000_000_000, (num % 1_000_000_000) / 1e9


def _triggers(i0, frac, amp, lsb, sigma, thr_counts, thr_v, shape, entropy):
    """The recorder's trigger decision for every (event, channel) that could reach threshold.

    Candidates have a noise-free peak within 6 noise rms of the threshold or above (a
    6-sigma excursion in a ~300-sample window: p < 3e-7). Returns the triggered pairs in
    event-major order: (events, channel indices, trigger samples, window noise).
    """
    w = shape.trigger_window
    cand_e, cand_c = np.nonzero(amp >= thr_v - 6 * sigma)
    n_ch = amp.shape[1]
    parts = []
    for b in range(0, cand_e.size, 5000):  # bounded memory (< 45 MB of window noise)
        e, c = cand_e[b:b + 5000], cand_c[b:b + 5000]
        ev = np.unique(e)
        noise = event_window_noise(entropy, ev, n_ch, w)[np.searchsorted(ev, e), c]
        j = trigger_scan(frac[e, c], amp[e, c] / lsb, noise, sigma / lsb, thr_counts, shape)
        ok = j >= 0
        parts.append((e[ok], c[ok], i0[e[ok], c[ok]] + j[ok], noise[ok]))
    if not parts:
        z = np.zeros(0, dtype=np.int64)
        return z, z, z, np.zeros((0, w), dtype=np.float32)
    return tuple(np.concatenate(x) for x in zip(*parts, strict=True))


class _Renderer:
    """Makes int16 records: own burst + overlapping bursts of the channel + noise."""

    def __init__(self, i0, frac, amp, lsb, sigma, shape, n_samples, entropy, support):
        self.i0, self.frac, self.amp = i0, frac, amp  # (n_events, n_channels)
        self.lsb, self.sigma, self.shape, self.n = lsb, sigma, shape, n_samples
        self.entropy, self.support = entropy, support
        self.order = np.argsort(i0, axis=0, kind="stable")  # events by arrival, per channel
        self.sorted_i0 = np.take_along_axis(i0, self.order, axis=0)

    def render(self, start, ch_idx, own_event, noise_keys, window=None):
        """Records starting at sample ``start`` on channel indices ``ch_idx``.

        ``own_event`` is the event each record was triggered by (-1: none, continuous).
        ``window`` = (pos, noise, trig_pos, thr_counts): the trigger-window noise (rows of
        shape.trigger_window samples) replaces the record noise from sample ``pos`` on, so
        the record holds the very samples the trigger decision saw; the trigger sample
        ``trig_pos`` is kept at >= thr_counts even if float rounding differs by one count.
        Returns (counts int16 (n, n_samples), clipped bool (n,), other bursts per record).
        """
        n_rec, ns = start.size, self.n
        own = own_event >= 0
        if own.all():  # triggered records: fill in place, no copy
            e, c = own_event, ch_idx
            out = burst_matrix((self.i0[e, c] - start).astype(float) + self.frac[e, c], ns,
                               self.shape)
            out *= (self.amp[e, c] / self.lsb).astype(np.float32)[:, None]
        else:
            out = np.zeros((n_rec, ns), dtype=np.float32)
        if own.any() and not own.all():
            e, c = own_event[own], ch_idx[own]
            off = (self.i0[e, c] - start[own]).astype(float) + self.frac[e, c]
            out[own] = burst_matrix(off, ns, self.shape) * (self.amp[e, c] / self.lsb)[:, None]
        # other bursts reaching into each record: arrivals in (start - support, start + ns)
        rows, evs = [], []
        for c in np.unique(ch_idx):
            sel = np.flatnonzero(ch_idx == c)
            col = self.sorted_i0[:, c]
            lo = np.searchsorted(col, start[sel] - self.support, side="right")
            hi = np.searchsorted(col, start[sel] + ns, side="left")
            cnt = hi - lo
            if cnt.sum() == 0:
                continue
            r = np.repeat(sel, cnt)
            pos = np.repeat(lo - np.cumsum(cnt) + cnt, cnt) + np.arange(cnt.sum())
            ev = self.order[pos, c]
            keep = ev != own_event[r]
            rows.append(r[keep])
            evs.append(ev[keep])
        n_other = np.zeros(n_rec, dtype=np.int64)
        if rows:
            r, ev = np.concatenate(rows), np.concatenate(evs)
            n_other = np.bincount(r, minlength=n_rec)
            c = ch_idx[r]
            for b in range(0, r.size, 4096):  # bounded memory when many bursts overlap
                rb, eb, cb = r[b:b + 4096], ev[b:b + 4096], c[b:b + 4096]
                off = (self.i0[eb, cb] - start[rb]).astype(float) + self.frac[eb, cb]
                vals = burst_matrix(off, ns, self.shape) * (self.amp[eb, cb] / self.lsb)[:, None]
                np.add.at(out, rb, vals)
        noise = record_noise(self.entropy, noise_keys, ns)
        if window is not None:
            pos, wnoise, trig_pos, thr_counts = window
            cols = pos[:, None] + np.arange(wnoise.shape[1])[None, :]
            noise[np.arange(n_rec)[:, None], cols] = wnoise
        noise *= np.float32(self.sigma / self.lsb)
        out += noise
        counts, clipped = quantize(out)
        if window is not None:
            rr = np.arange(n_rec)
            v = counts[rr, trig_pos].astype(np.int32)
            low = np.abs(v) < thr_counts
            counts[rr[low], trig_pos[low]] = np.where(v[low] < 0, -thr_counts, thr_counts)
        return counts, clipped, n_other


def synthesize(
    catalog: pd.DataFrame | str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    *,
    sensors: pd.DataFrame | str | os.PathLike[str] | None = None,
    snr_db: float = 20.0,
    fs: float = 10e6,
    format: str = "tradb",
    mode: str = "triggered",
    seed: int | None = None,
    wave_speed_m_s: float = 1600.0,
    kappa_per_m: float = 5.0,
    f0_hz: float = 150e3,
    rise_s: float = 20e-6,
    decay_s: float = 100e-6,
    record_samples: int = 4096,
    pretrigger_samples: int = 1024,
    threshold_db: float | None = None,
    threshold_sigma: float = 5.0,
    events_per_file: int | None = None,
    max_bytes: float = budget.DEFAULT_MAX_BYTES,
    ref_amplitude_v: float = 100e-6,
    ref_distance_m: float = 0.07,
    min_distance_m: float = 0.005,
    overwrite: bool = False,
    dry_run: bool = False,
    log_fn: Callable[[str], None] | None = None,
) -> pd.DataFrame:
    """Write synthetic recorder files and the ground truth of a model catalog.

    Parameters
    ----------
    catalog : DataFrame or path
        Model catalog (columns event_id, time_s [s], amp_src, x_m, y_m, z_m [m] at least; eps,
        s, line_id are copied to the truth when present), e.g. from ``cdm.simulate``.
    out_dir : path
        Output directory: recorder files, ``truth.parquet``, ``sensors.csv``, ``synth.json``.
    sensors : DataFrame or CSV path, optional
        Sensor table (channel, x_m, y_m, z_m); default: 8 sensors on the 70 mm cylinder wall.
    snr_db : float
        SNR in dB of a unit source at ``ref_distance_m`` (sets the noise rms, see module doc).
    fs : float
        Sampling rate in Hz; must divide 1e7 for tradb and 1e6 for MiniSEED.
    format : {"tradb", "mseed"}
    mode : {"triggered", "continuous"}
        Triggered: one record per recorded (event, channel) with pretrigger. Continuous: one
        stream per channel from 0 to the end of the last burst, stored in chunks of
        ``record_samples`` (pretrigger 0).
    seed : int, optional
        Seed of all noise (fresh entropy if None; the entropy used is in the metadata).
    wave_speed_m_s, kappa_per_m : float
        Wave speed (m/s) and amplitude attenuation (nepers/m).
    f0_hz, rise_s, decay_s : float
        Burst frequency (Hz), linear rise time (s) and exponential decay time (s).
    record_samples, pretrigger_samples : int
        Record length and pretrigger, in samples.
    threshold_db : float, optional
        Recorder threshold in dB_AE (re 1 uV); default ``threshold_sigma`` noise rms.
    threshold_sigma : float
        Default threshold in units of the noise rms (5).
    events_per_file : int, optional
        Triggered mode: events per recorder file (files ``synth_0000.tradb``, ...); default
        one file ``synth.tradb``.
    max_bytes : float
        Refuse runs whose recorder files would exceed this many bytes (default 2 GiB).
    ref_amplitude_v, ref_distance_m, min_distance_m : float
        Volt scale (V at the reference distance for amp_src = 1), reference distance (m),
        and the smallest distance used for spreading (m).
    overwrite : bool
        Replace existing recorder files in ``out_dir`` (default: refuse).
    dry_run : bool
        Only plan: return the truth table with the planned files, write nothing.
    log_fn : callable, optional
        Receives the one-line size statement before writing (default: the module logger).

    Returns
    -------
    DataFrame
        The truth, one row per (event, channel): event_id, channel, arrival_ns, arrival_s,
        amplitude_v (continuous noise-free peak), distance_m, snr_db, file plus
        peak_sampled_v (noise-free peak on the sample grid), recorded, record (TRAI, -1 if not
        recorded or continuous), trigger_ns, record_start_ns, pretrigger, arrival_sample,
        peak_recorded_v (largest |sample| of the record), clipped, overlaps (number of other
        bursts reaching into the record), source_ns, time_s, amp_src, x_m, y_m, z_m (and eps,
        s, line_id when in the catalog). ``attrs["metadata"]`` holds settings and the plan.
    """
    say = log_fn if log_fn is not None else log.info
    if format not in ("tradb", "mseed"):
        raise ParameterError(f"format: expected 'tradb' or 'mseed', got {format!r}")
    if mode not in ("triggered", "continuous"):
        raise ParameterError(f"mode: expected 'triggered' or 'continuous', got {mode!r}")
    if format == "tradb":
        from aekit.synth.tradb_write import ticks_per_sample

        ticks_per_sample(fs)
    else:
        from aekit.synth.mseed_write import check_mseed_rate

        check_mseed_rate(fs)
    fs_int = round(float(fs)) if np.isfinite(fs) else 0
    if not math.isfinite(snr_db):
        raise ParameterError(f"snr_db: must be finite, got {snr_db}")
    if not -20.0 <= snr_db <= 120.0:
        # below -20 dB the noise is 10x a unit source and (at the default threshold of
        # 5 noise rms) no channel of any realistic event would trigger: nothing to record
        raise ParameterError(f"snr_db: must be within [-20, 120] dB, got {snr_db}")
    if not threshold_sigma > 0:
        raise ParameterError(f"threshold_sigma: must be > 0, got {threshold_sigma}")
    if threshold_db is not None and not math.isfinite(threshold_db):
        raise ParameterError(f"threshold_db: must be finite dB_AE, got {threshold_db}")
    n_s = _check_int("record_samples", record_samples, 16, MAX_RECORD_SAMPLES)
    pre = _check_int("pretrigger_samples", pretrigger_samples, 0, n_s - 1)
    if events_per_file is not None:
        if mode == "continuous":
            raise ParameterError("events_per_file: only for mode='triggered' (one stream file)")
        events_per_file = _check_int("events_per_file", events_per_file, 1, 2**62)
    if not max_bytes > 0:
        raise ParameterError(f"max_bytes: must be > 0, got {max_bytes}")
    shape = BurstShape(f0_hz, rise_s, decay_s, float(fs_int))
    if n_s - pre < shape.trigger_window:
        raise ParameterError(
            f"record_samples: {n_s} - pretrigger {pre} leaves fewer than the "
            f"{shape.trigger_window} samples of the rise and trigger window"
        )
    seq = np.random.SeedSequence(seed)
    entropy = int(seq.entropy)

    cat, cat_meta = _load_catalog(catalog)
    sens = sensor_table(sensors)
    out_dir = Path(out_dir)
    n_ev, n_ch = len(cat), len(sens)
    if n_ev * n_ch > MAX_TRUTH_ROWS:  # refuse before allocating (events x channels) arrays
        raise ParameterError(
            f"catalog: {n_ev} events x {n_ch} channels = {n_ev * n_ch} truth rows exceeds "
            f"{MAX_TRUTH_ROWS:.0e}; synthesize the catalog in parts (rows by time)"
        )
    channels = sens["channel"].to_numpy(np.int64)

    # geometry and propagation, (events, channels)
    src = cat[["x_m", "y_m", "z_m"]].to_numpy(float)
    dist = distances_m(src, sens[["x_m", "y_m", "z_m"]].to_numpy(float))
    source_ns = np.rint(cat["time_s"].to_numpy(float) * 1e9).astype(np.int64)
    arrival_ns = source_ns[:, None] + travel_ns(dist, wave_speed_m_s)
    amp = amplitudes_v(
        cat["amp_src"].to_numpy(float), dist, ref_amplitude_v=ref_amplitude_v,
        ref_distance_m=ref_distance_m, kappa_per_m=kappa_per_m, min_distance_m=min_distance_m,
    )
    sigma = ref_amplitude_v / 10 ** (snr_db / 20)
    thr0 = 1e-6 * 10 ** (threshold_db / 20) if threshold_db is not None else threshold_sigma * sigma
    # one count resolves the noise (<= sigma/8 when the range allows, never coarser than
    # sigma or thr/4) and, when possible, the largest peak fits in int16
    amax = float(amp.max())
    lsb_want = min(max(sigma / 8, (amax + 6 * sigma) / INT16_MAX), sigma, thr0 / 4)
    # the threshold a whole number of counts, so that it reads back exactly
    thr_counts = max(1, int(np.floor(thr0 / lsb_want * (1 + 1e-12))))
    lsb = thr0 / thr_counts
    thr_v = thr_counts * lsb
    recorded = amp >= thr_v
    i0, frac = _arrival_samples(arrival_ns, fs_int)
    ns_per_sample = 1_000_000_000 // fs_int
    support = shape.support(amax / (TAIL_FRACTION_OF_SIGMA * sigma))
    ext = "tradb" if format == "tradb" else "mseed"

    # ---- the records
    if mode == "triggered":
        rec_e, rec_c, trig, win = _triggers(i0, frac, amp, lsb, sigma, thr_counts, thr_v, shape,
                                            entropy)
        recorded = np.zeros_like(recorded)
        recorded[rec_e, rec_c] = True
        start = np.maximum(trig - pre, 0)
        rec_pre = trig - start
        group = rec_e // events_per_file if events_per_file else np.zeros_like(rec_e)
        n_files = int(-(-n_ev // events_per_file)) if events_per_file else 1
        order = np.lexsort((rec_c, start, group))
        rec_e, rec_c, trig, start, rec_pre, group, win = (
            x[order] for x in (rec_e, rec_c, trig, start, rec_pre, group, win)
        )
        trai = np.arange(1, rec_e.size + 1, dtype=np.int64)
        width = max(4, len(str(n_files - 1)))
        names = ([f"synth.{ext}"] if n_files == 1
                 else [f"synth_{g:0{width}d}.{ext}" for g in range(n_files)])
        n_records = int(rec_e.size)
    else:
        end = int((i0 + support).max())
        n_chunks = -(-end // n_s)
        names, n_files = [f"synth.{ext}"], 1
        n_records = n_chunks * n_ch
    est = budget.estimate_bytes(format, n_records, n_s, n_files)
    plan = budget.Plan(mode, format, n_ev, n_ch, n_records, n_s, n_files, est, names)
    budget.check(plan, max_bytes, out_dir)
    say(f"aekit synth: {plan.describe()} into {out_dir}")

    # ---- truth (event-major, channel-minor)
    ee, cc = np.meshgrid(np.arange(n_ev), np.arange(n_ch), indexing="ij")
    ee, cc = ee.ravel(), cc.ravel()
    t_record = np.full(n_ev * n_ch, -1, dtype=np.int64)
    t_start = np.full(n_ev * n_ch, -1, dtype=np.int64)
    t_trig = np.full(n_ev * n_ch, -1, dtype=np.int64)
    t_pre = np.full(n_ev * n_ch, -1, dtype=np.int64)
    t_file = np.full(n_ev * n_ch, "", dtype=object)
    t_asample = np.full(n_ev * n_ch, np.nan)
    if mode == "triggered":
        idx = rec_e * n_ch + rec_c
        t_record[idx], t_start[idx], t_trig[idx], t_pre[idx] = trai, start, trig, rec_pre
        t_file[idx] = np.asarray(names, dtype=object)[group]
        t_asample[idx] = (i0[rec_e, rec_c] - start) + frac[rec_e, rec_c]
    else:
        t_file[:] = names[0]
        t_asample = (i0 + frac).ravel()
    a_flat = amp.ravel()
    # noise-free peak on the sample grid: the crest at t = rise falls between samples
    g_peak = sampled_peak(frac, shape)
    truth = pd.DataFrame(
        {
            "event_id": cat["event_id"].to_numpy()[ee],
            "channel": channels[cc],
            "arrival_ns": arrival_ns.ravel(),
            "arrival_s": arrival_ns.ravel() / 1e9,
            "amplitude_v": a_flat,
            "peak_sampled_v": a_flat * g_peak,
            "distance_m": dist.ravel(),
            "snr_db": 20 * np.log10(a_flat / sigma),
            "file": t_file.astype(str),
            "recorded": recorded.ravel(),
            "record": t_record,
            "trigger_ns": np.where(t_trig >= 0, t_trig * ns_per_sample, -1),
            "record_start_ns": np.where(t_start >= 0, t_start * ns_per_sample, -1),
            "pretrigger": t_pre,
            "arrival_sample": t_asample,
            "peak_recorded_v": np.full(n_ev * n_ch, np.nan),
            "clipped": np.zeros(n_ev * n_ch, dtype=bool),
            "overlaps": np.zeros(n_ev * n_ch, dtype=np.int64),
            "source_ns": source_ns[ee],
            "time_s": cat["time_s"].to_numpy(float)[ee],
            "amp_src": cat["amp_src"].to_numpy(float)[ee],
            "x_m": src[ee, 0], "y_m": src[ee, 1], "z_m": src[ee, 2],
        }
    )
    for col in _CATALOG_EXTRA:
        if col in cat.columns:
            truth[col] = cat[col].to_numpy()[ee]

    settings = {
        "snr_db": snr_db, "fs": fs_int, "format": format, "mode": mode, "seed": seed,
        "entropy": str(entropy), "wave_speed_m_s": wave_speed_m_s, "kappa_per_m": kappa_per_m,
        "f0_hz": f0_hz, "rise_s": rise_s, "decay_s": decay_s, "record_samples": n_s,
        "pretrigger_samples": pre, "threshold_db": threshold_db,
        "threshold_sigma": threshold_sigma, "events_per_file": events_per_file,
        "ref_amplitude_v": ref_amplitude_v, "ref_distance_m": ref_distance_m,
        "min_distance_m": min_distance_m,
    }
    derived = {
        "noise_rms_v": sigma, "threshold_v": thr_v, "threshold_counts": thr_counts,
        "lsb_v": lsb, "tr_mv": lsb * 1e3, "support_samples": support,
        "acquisition_start_ns": 0,
        "snr_convention": "snr_db = 20 log10(ref_amplitude_v / noise_rms): a unit source at "
        "ref_distance_m; truth snr_db = 20 log10(amplitude_v / noise_rms)",
        "amplitude_model": "A = ref_amplitude_v * amp_src * (ref_distance_m / r) * "
        "exp(-kappa_per_m * (r - ref_distance_m)), r >= min_distance_m",
    }
    meta = {"seed": seed, "entropy": str(entropy), "synth": settings, "derived": derived,
            "plan": plan.to_dict(), "files": names, "catalog_metadata": cat_meta}
    truth.attrs["metadata"] = meta
    if dry_run:
        return truth

    existing = [n for n in names if (out_dir / n).exists()]
    if existing and not overwrite:
        raise OutputError(
            f"{out_dir / existing[0]}: exists; choose an empty directory or pass overwrite=True"
        )

    renderer = _Renderer(i0, frac, amp, lsb, sigma, shape, n_s, entropy, support)
    per_chunk = max(1, CHUNK_SAMPLES // n_s)
    peak = truth["peak_recorded_v"].to_numpy().copy()
    clipped = truth["clipped"].to_numpy().copy()
    overlaps = np.zeros(len(truth), dtype=np.int64)

    def open_writer(name: str):
        layout = mode
        if format == "tradb":
            from aekit.synth.tradb_write import TradbWriter

            return TradbWriter(out_dir / name, channels.tolist(), lsb, fs_int, layout)
        from aekit.synth.mseed_write import MseedWriter

        return MseedWriter(out_dir / name, lsb, fs_int, layout)

    if mode == "triggered":
        bounds = np.searchsorted(group, np.arange(n_files + 1))
        for g, name in enumerate(names):
            with open_writer(name) as w:
                for b in range(bounds[g], bounds[g + 1], per_chunk):
                    sl = slice(b, min(b + per_chunk, bounds[g + 1]))
                    e, c = rec_e[sl], rec_c[sl]
                    keys = np.stack([np.zeros_like(e), e, channels[c]], axis=1)
                    window = (i0[e, c] - start[sl], win[sl], rec_pre[sl], thr_counts)
                    counts, clip, n_other = renderer.render(start[sl], c, e, keys, window)
                    w.write(start[sl], trai[sl], channels[c], rec_pre[sl], thr_counts, counts)
                    idx = e * n_ch + c
                    peak[idx] = np.abs(counts.astype(np.int32)).max(axis=1) * lsb
                    clipped[idx] = clip
                    overlaps[idx] = n_other
    else:
        with open_writer(names[0]) as w:
            tot = n_chunks * n_ch
            for b in range(0, tot, per_chunk):
                j = np.arange(b, min(b + per_chunk, tot))
                k, c = j // n_ch, j % n_ch
                st = k * n_s
                keys = np.stack([np.ones_like(k), k, channels[c]], axis=1)
                counts, _, _ = renderer.render(st, c, np.full(j.size, -1), keys)
                w.write(st, j + 1, channels[c], np.zeros_like(j), thr_counts, counts)
    truth["peak_recorded_v"] = peak
    truth["clipped"] = clipped
    truth["overlaps"] = overlaps

    from aekit.tables import write_json, write_table

    write_table(truth, out_dir / "truth.parquet", metadata=meta)
    write_table(sens, out_dir / "sensors.csv")
    write_json(meta, out_dir / "synth.json")
    return truth
