"""Windowed AE activity: hit and event counts, energy and signal strength per time window.

The paper (Hidalgo et al.) sums the AE "energy" of the hits in 30 s intervals; its energy is
the rectified area after the onset, i.e. the signal strength. Both sums are given, named apart:
``energy_eu`` (integral of v^2, eu) and ``signal_strength_vs`` (integral of |v|, V s).

Windows are half-open, ``[start, end)``, on ``onset_s`` (seconds since the run start), anchored
at 0 (or at the window boundary below the earliest time if times are negative) and covering
every hit (and the load curve, when given). Empty windows are present with zeros.

A load curve (CSV: time plus displacement or strain, optionally force) adds, per window, the
curve interpolated linearly at the window centre: ``strain`` (and ``displacement``, ``force``
when present; strain from displacement needs the specimen height, eps = displacement / h).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pandas as pd

from aekit.errors import InputError, ParameterError

__all__ = ["ACTIVITY_COLUMNS", "activity", "read_load_curve"]

ACTIVITY_COLUMNS = [
    "window_start_s",
    "window_end_s",
    "n_hits",
    "n_events",
    "energy_eu",
    "cumulative_energy_eu",
]

#: more windows than this is a time-base error, not a measurement (1e7 windows ~ 0.5 GB)
MAX_WINDOWS = 10_000_000

# accepted header names (lower case, units in brackets/parentheses and after "_" stripped)
_ALIASES = {
    "time_s": ("time", "t", "time_s", "zeit", "seconds", "test_time"),
    "displacement": ("displacement", "disp", "position", "crosshead", "traverse", "weg", "stroke"),
    "strain": ("strain", "eps", "epsilon"),
    "force": ("force", "load", "f", "kraft"),
}


def _norm(name: str) -> str:
    n = str(name).strip().lower()
    n = re.sub(r"[\[(].*?[\])]", "", n).strip()  # "Force [N]" -> "force"
    n = re.sub(r"\s+", "_", n)
    return n


def _find(cols: dict[str, str], kind: str) -> str | None:
    for alias in _ALIASES[kind]:
        for norm, orig in cols.items():
            if norm == alias or (norm.split("_")[0] == alias and kind != "time_s"):
                return orig
    # time_s also accepts "time_s", "time_sec" and similar
    if kind == "time_s":
        for norm, orig in cols.items():
            if norm.startswith("time"):
                return orig
    return None


def read_load_curve(path: str | os.PathLike[str], *, height: float | None = None) -> pd.DataFrame:
    """Read a loading-machine curve from CSV.

    Parameters
    ----------
    path : path-like
        CSV with a header: a time column (``time``, ``t``, ``time_s``, ``Time [s]``, ...; seconds
        since the start of the AE run) and at least one of displacement (``displacement``,
        ``disp``, ...), strain (``strain``, ``eps``) and force (``force``, ``load``, ``F``).
        Units in brackets are ignored; values are taken as they are.
    height : float, optional
        Specimen height in the displacement's unit: strain = displacement / height when the
        file has no strain column.

    Returns
    -------
    DataFrame
        ``time_s`` (increasing) plus ``displacement``, ``strain``, ``force`` where available.

    Raises
    ------
    InputError
        Missing/empty/unparsable file, no time column, no displacement/strain/force column,
        non-numeric values or decreasing time (the message names the file and column).
    """
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: no such load-curve file")
    if path.is_dir() or path.stat().st_size == 0:
        raise InputError(f"{path}: load curve is empty or not a file")
    try:
        raw = pd.read_csv(path, sep=None, engine="python")
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not a readable CSV load curve ({exc})") from exc
    cols = {_norm(c): c for c in raw.columns}
    tcol = _find(cols, "time_s")
    if tcol is None:
        raise InputError(
            f"{path}: no time column (expected e.g. 'time' or 'time_s'; has "
            f"{', '.join(map(str, raw.columns))})"
        )
    out = {"time_s": tcol}
    for kind in ("displacement", "strain", "force"):
        c = _find({k: v for k, v in cols.items() if v != tcol}, kind)
        if c is not None:
            out[kind] = c
    if len(out) == 1:
        raise InputError(
            f"{path}: no displacement, strain or force column (has "
            f"{', '.join(map(str, raw.columns))})"
        )
    df = pd.DataFrame()
    for kind, c in out.items():
        v = pd.to_numeric(raw[c], errors="coerce")
        bad = v.isna() & raw[c].notna()
        if bad.any():
            row = int(np.flatnonzero(bad.to_numpy())[0]) + 2  # 1-based, after the header
            raise InputError(
                f"{path}: column {c!r} line {row}: not a number ({raw[c].iloc[row - 2]!r})"
            )
        df[kind] = v.to_numpy(float)
    df = df.dropna(subset=["time_s"]).reset_index(drop=True)
    if len(df) < 2:
        raise InputError(f"{path}: load curve needs at least 2 rows with a time")
    if np.any(np.diff(df["time_s"].to_numpy()) < 0):
        i = int(np.flatnonzero(np.diff(df["time_s"].to_numpy()) < 0)[0]) + 1
        raise InputError(f"{path}: column {tcol!r} decreases at data row {i + 1}")
    if "strain" not in df.columns and "displacement" in df.columns and height is not None:
        if not height > 0:
            raise ParameterError(f"height: must be > 0, got {height!r}")
        df["strain"] = df["displacement"] / float(height)
    return df


def _counts_in(times: np.ndarray, values: np.ndarray | None, edges: np.ndarray) -> np.ndarray:
    """Per-window sums of ``values`` (or counts) for half-open windows [edges[i], edges[i+1])."""
    idx = np.searchsorted(edges, times, side="right") - 1  # t == edge goes to the window it opens
    n = len(edges) - 1
    ok = (idx >= 0) & (idx < n)
    w = None if values is None else np.nan_to_num(values[ok], nan=0.0)
    return np.bincount(idx[ok], weights=w, minlength=n)


def activity(
    hits: pd.DataFrame,
    events: pd.DataFrame | None = None,
    *,
    window: float = 30.0,
    load: pd.DataFrame | str | os.PathLike[str] | None = None,
    height: float | None = None,
    start_s: float | None = None,
    end_s: float | None = None,
) -> pd.DataFrame:
    """AE activity per time window.

    Parameters
    ----------
    hits : DataFrame
        Hit table with ``onset_s`` (s since the run start) and ``energy_eu``
        (``signal_strength_vs`` optional).
    events : DataFrame, optional
        Events table with ``onset_s``; default: :func:`aekit.build_events` on ``hits`` with its
        default parameters.
    window : float
        Window length in seconds (> 0).
    load : DataFrame or path, optional
        Load curve (:func:`read_load_curve` or its output) on the same time axis.
    height : float, optional
        Specimen height for strain from displacement (see :func:`read_load_curve`).
    start_s, end_s : float, optional
        Time span to cover; default from 0 (or the first window below the earliest time) to
        the window holding the last hit or the end of the load curve.

    Returns
    -------
    DataFrame
        window_start_s, window_end_s, n_hits, n_events, energy_eu, cumulative_energy_eu,
        signal_strength_vs, cumulative_signal_strength_vs; plus strain / displacement / force
        at the window centre when a load curve is given.
    """
    if not (np.isfinite(window) and window > 0):
        raise ParameterError(f"window: must be a positive number of seconds, got {window!r}")
    if not isinstance(hits, pd.DataFrame):
        raise InputError(f"hits: expected a DataFrame, got {type(hits).__name__}")
    missing = [c for c in ("onset_s", "energy_eu") if c not in hits.columns]
    if missing:
        raise InputError(f"hits: missing column(s) {', '.join(missing)}")
    if events is None:
        from aekit.events import build_events

        need = [c for c in ("channel", "onset_ns", "amplitude_v") if c not in hits.columns]
        if need and len(hits):
            raise InputError(
                f"hits: missing column(s) {', '.join(need)} to build the events "
                "(or pass events=)"
            )

        events = build_events(hits) if len(hits) else pd.DataFrame({"onset_s": []})
    if "onset_s" not in events.columns:
        raise InputError("events: missing column onset_s")
    curve = None
    if load is not None:
        curve = load if isinstance(load, pd.DataFrame) else read_load_curve(load, height=height)
        if "time_s" not in curve.columns:
            raise InputError("load: missing column time_s")
        if height is not None and "strain" not in curve.columns and "displacement" in curve:
            curve = curve.assign(strain=curve["displacement"] / float(height))
    th = hits["onset_s"].to_numpy(float)
    te = events["onset_s"].to_numpy(float)
    if np.isnan(th).any():
        raise InputError("hits: onset_s has NaN values")
    times = [th, te] + ([curve["time_s"].to_numpy(float)] if curve is not None else [])
    allt = np.concatenate(times)
    lo = float(np.nanmin(allt)) if len(allt) else 0.0
    if start_s is None:
        start_s = 0.0 if lo >= 0 else np.floor(lo / window) * window
    if end_s is None:
        hi_hit = max(th.max() if len(th) else start_s, te.max() if len(te) else start_s)
        n_w = int(np.floor((hi_hit - start_s) / window)) + 1  # the window holding the last hit
        if curve is not None:
            n_w = max(n_w, int(np.ceil((curve["time_s"].max() - start_s) / window)))
    else:
        if not end_s > start_s:
            raise ParameterError(f"end_s: must be > start_s ({start_s}), got {end_s!r}")
        n_w = int(np.ceil((end_s - start_s) / window))
    n_w = max(n_w, 1)
    if n_w > MAX_WINDOWS:
        # one far-off onset (a corrupted header's date, mixed time bases) must not fill memory
        raise InputError(
            f"hits: times span {n_w * window:.3g} s, {n_w:.3g} windows of {window:g} s "
            f"(> {MAX_WINDOWS:.0e}); do all inputs share one time base?"
        )
    # edges from integer multiples: no drift of accumulated float additions
    edges = start_s + window * np.arange(n_w + 1, dtype=float)
    energy = _counts_in(th, hits["energy_eu"].to_numpy(float), edges)
    out = {
        "window_start_s": edges[:-1],
        "window_end_s": edges[1:],
        "n_hits": _counts_in(th, None, edges).astype(np.int64),
        "n_events": _counts_in(te, None, edges).astype(np.int64),
        "energy_eu": energy,
        "cumulative_energy_eu": np.cumsum(energy),
    }
    if "signal_strength_vs" in hits.columns:
        ss = _counts_in(th, hits["signal_strength_vs"].to_numpy(float), edges)
        out["signal_strength_vs"] = ss
        out["cumulative_signal_strength_vs"] = np.cumsum(ss)
    if curve is not None:
        mid = 0.5 * (edges[:-1] + edges[1:])
        tc = curve["time_s"].to_numpy(float)
        for kind in ("strain", "displacement", "force"):
            if kind in curve.columns:
                v = curve[kind].to_numpy(float)
                ok = np.isfinite(v)
                # outside the curve's time span: NaN, not the clamped end value
                val = np.interp(mid, tc[ok], v[ok], left=np.nan, right=np.nan)
                out[kind] = val
    return pd.DataFrame(out)
