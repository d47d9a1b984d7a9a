"""Example waveforms of a report: a few hits read back with ``aekit.read``, re-picked with
``aekit.pick``, with the processed onset and (synthetic runs) the true arrival alongside."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from aekit.errors import AekitError

__all__ = ["example_waveforms", "select_hits"]

#: Samples kept before / after the onset when cutting a hit out of a continuous stream.
_PRE, _POST = 400, 2000


def select_hits(hits: pd.DataFrame, n: int = 4) -> pd.DataFrame:
    """Choose ``n`` hits spread over the amplitude range (largest included).

    Hits whose file no longer exists are skipped. Returns the chosen rows (original index).
    """
    if hits.empty or n <= 0 or "file" not in hits:
        return hits.iloc[:0]
    h = hits[np.isfinite(hits["amplitude_v"].to_numpy(dtype=float))]
    exists = {f: Path(f).is_file() for f in h["file"].astype(str).unique()}
    h = h[h["file"].astype(str).map(exists)]
    if h.empty:
        return h
    h = h.sort_values("amplitude_v", kind="stable")
    # quantiles 0.25 .. 1 of amplitude: small, typical and the largest bursts
    pos = np.unique(np.round(np.linspace(0.25, 1.0, n) * (len(h) - 1)).astype(int))
    return h.iloc[pos]


def _find_trace(stream: Any, channel: int, record: int) -> Any:
    for tr in stream:
        st = tr.stats.get("aekit", {})
        if int(st.get("channel", -99)) == channel and int(st.get("record", -99)) == record:
            return tr
    return None


def example_waveforms(
    hits: pd.DataFrame,
    *,
    n: int = 4,
    matched: pd.DataFrame | None = None,
    picker: str | None = None,
    picker_options: dict[str, Any] | None = None,
) -> tuple[list[dict[str, Any]], list[str]]:
    """Read, re-pick and describe ``n`` example hits.

    Parameters
    ----------
    hits : DataFrame
        Contract hit columns (file, channel, record, onset_sample, amplitude_v, threshold_v).
    matched : DataFrame, optional
        Output of :func:`aekit.report.analysis.match_truth`; adds the true arrival.
    picker : str, optional
        Picker for ``aekit.pick`` (default: the library default).
    picker_options : dict, optional
        Its options (as the run used them, e.g. the burst shape of the two-step picker).

    Returns
    -------
    waves : list of dict
        Inputs of :func:`aekit.report.figures.waveforms_figure` (+ JSON-ready fields).
    notes : list of str
        Why a selected hit could not be shown (unreadable file, missing trace, ...).
    """
    notes: list[str] = []
    sel = select_hits(hits, n)
    if sel.empty:
        return [], ["no hit with a readable recorder file"]
    try:
        from aekit import pick, read
    except ImportError as exc:
        return [], [f"waveforms not shown: {exc}"]
    arrival: dict[int, int] = {}
    if matched is not None and not matched.empty:
        ok = matched["hit_index"].to_numpy() >= 0
        arrival = dict(
            zip(
                matched["hit_index"].to_numpy()[ok].tolist(),
                matched["arrival_ns"].to_numpy()[ok].tolist(),
                strict=True,
            )
        )
    waves: list[dict[str, Any]] = []
    streams: dict[tuple[str, int | None], Any] = {}
    for idx, row in sel.iterrows():  # a handful of hits, not a hot path
        f = str(row["file"])
        ch, rec = int(row["channel"]), int(row.get("record", -1))
        # a .tradb can hold many records: read only this channel (the plugin's filter)
        key = (f, ch) if f.lower().endswith(".tradb") else (f, None)
        try:
            if key not in streams:
                streams[key] = read(f) if key[1] is None else read(f, channel=ch)
        except (AekitError, OSError) as exc:
            notes.append(f"{f}: not readable ({exc})")
            streams[key] = None
        st = streams[key]
        if st is None:
            continue
        tr = _find_trace(st, ch, rec)
        if tr is None:
            notes.append(f"{f}: no trace for channel {ch}, record {rec}")
            continue
        fs = float(tr.stats.sampling_rate)
        data = np.asarray(tr.data, dtype=float)
        onset = float(row.get("onset_sample", np.nan))
        offset = 0
        if rec < 0 and np.isfinite(onset):
            # continuous stream: cut the hit out so that it is visible
            offset = max(0, int(onset) - _PRE)
            data = data[offset:int(onset) + _POST]
            onset -= offset
        kwargs = {**(picker_options or {}), **({} if picker is None else {"method": picker})}
        try:
            p = pick(data, fs, **kwargs)
            pk, quality = float(p.onset), float(p.quality)
        except AekitError as exc:
            notes.append(f"{f} ch {ch} rec {rec}: pick failed ({exc})")
            pk, quality = float("nan"), 0.0
        truth = None
        if int(idx) in arrival and np.isfinite(onset):
            # relative to the hit's own onset: independent of how start times were stored
            truth = onset + (arrival[int(idx)] - int(row["onset_ns"])) * fs / 1e9
        thr = float(row.get("threshold_v", np.nan))
        amp = float(row["amplitude_v"])
        waves.append(
            {
                "file": f,
                "channel": ch,
                "record": rec,
                "fs": fs,
                "data": data,
                "pick": pk,
                "pick_quality": quality,
                "hit_onset": onset,
                "truth": truth,
                "threshold_v": thr,
                "amplitude_v": amp,
                "title": f"{Path(f).name}  channel {ch}  record {rec}  "
                f"peak {amp * 1e3:.3g} mV  pick quality {quality:.2f}",
            }
        )
    return waves, notes
