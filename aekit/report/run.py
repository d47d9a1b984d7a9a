"""Load what ``aekit process`` wrote into one object, and find the truth of a synthetic run.

A report needs the run's tables (hits, events, activity, failures) and its summary; all but
hits are optional so that a report can be written of a partial or hand-made run. The truth
table of a synthetic run is looked up next to the inputs recorded in ``summary.json`` (an
input directory, or the directory of an input file), unless given explicitly.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from aekit.errors import InputError
from aekit.tables import read_table

__all__ = ["Run", "find_truth", "load_run"]

TRUTH_NAME = "truth.parquet"


@dataclass
class Run:
    """The tables and summary of one processed run (any table may be empty).

    Attributes
    ----------
    outdir : Path
        Directory written by ``aekit process``.
    summary : dict
        Content of ``summary.json`` (``{}`` when absent).
    hits, events, activity, failures : DataFrame
        The run's tables (contract columns); ``events``/``activity``/``failures`` may be empty.
    truth : DataFrame or None
        Ground truth of a synthetic run (contract columns), when found.
    truth_path : Path or None
        Where the truth table was read from.
    load : DataFrame or None
        The load curve (as returned by ``aekit.windows.read_load_curve``), when given.
    load_path : Path or None
    """

    outdir: Path
    summary: dict[str, Any]
    hits: pd.DataFrame
    events: pd.DataFrame
    activity: pd.DataFrame
    failures: pd.DataFrame
    truth: pd.DataFrame | None = None
    truth_path: Path | None = None
    load: pd.DataFrame | None = None
    load_path: Path | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def inputs(self) -> list[str]:
        """Input paths recorded in the summary (strings, as given to ``aekit process``)."""
        raw = self.summary.get("inputs", [])
        if isinstance(raw, (str, os.PathLike)):
            raw = [raw]
        return [str(p) for p in raw]

    def counts(self) -> dict[str, int]:
        """Counts of files, hits, events and failures (summary first, tables as fallback)."""
        c = dict(self.summary.get("counts", {}) or {})
        out = {
            "files": c.get("files"),
            "hits": c.get("hits", len(self.hits)),
            "events": c.get("events", len(self.events)),
            "failures": c.get("failures", c.get("failed", len(self.failures))),
        }
        if out["files"] is None:
            out["files"] = int(self.hits["file"].nunique()) if "file" in self.hits else 0
        return {k: int(v) for k, v in out.items()}


def _read_optional(path: Path) -> pd.DataFrame:
    if not path.exists():
        return pd.DataFrame()
    if path.stat().st_size == 0:  # failures.csv of a clean run may be empty
        return pd.DataFrame()
    try:
        return read_table(path)
    except InputError:
        if path.suffix == ".csv":
            # a header-only or blank CSV is a table with no rows, not an error
            return pd.DataFrame()
        raise


def find_truth(outdir: Path, summary: dict[str, Any]) -> Path | None:
    """Return the path of ``truth.parquet`` next to the run's inputs, or None.

    Looks in each input directory, the directory of each input file, and their parents
    (a synthetic run's recordings may sit in a sub-folder of the synth output).
    """
    raw = summary.get("inputs", [])
    if isinstance(raw, (str, os.PathLike)):
        raw = [raw]
    candidates: list[Path] = []
    for item in raw:
        p = Path(item)
        candidates.append(p)
        if not p.is_absolute():
            # relative inputs are relative to where 'aekit process' ran; try the run dir too
            candidates.append(outdir / p)
    seen: set[Path] = set()
    for p in candidates:
        base = p if p.is_dir() else p.parent
        for d in (base, base.parent):
            if d in seen:
                continue
            seen.add(d)
            if (d / TRUTH_NAME).is_file():
                return d / TRUTH_NAME
    return None


def _load_curve(path: Path) -> pd.DataFrame:
    try:
        from aekit.windows import read_load_curve
    except ImportError:  # signal chain not installed: read a plain CSV
        return read_table(path, format="csv")
    return read_load_curve(path)


def load_run(
    outdir: str | os.PathLike[str],
    *,
    truth: str | os.PathLike[str] | bool | None = None,
    load: str | os.PathLike[str] | None = None,
) -> Run:
    """Read the tables of a processed run.

    Parameters
    ----------
    outdir : path-like
        Directory written by ``aekit process`` (hits.parquet required).
    truth : path-like, bool or None
        Truth table of a synthetic run. None: look next to the inputs recorded in
        ``summary.json``; False: do not look; a path: read that file.
    load : path-like, optional
        Load curve CSV; default: the one recorded in the summary settings, if any.

    Returns
    -------
    Run

    Raises
    ------
    InputError
        ``outdir`` is not a directory, or hits.parquet is missing or unreadable.
    """
    out = Path(outdir)
    if not out.is_dir():
        raise InputError(f"{out}: not a directory written by 'aekit process'")
    hits_path = out / "hits.parquet"
    if not hits_path.exists():
        raise InputError(f"{hits_path}: no such file (is {out} an 'aekit process' output?)")
    summary: dict[str, Any] = {}
    spath = out / "summary.json"
    if spath.exists():
        try:
            summary = json.loads(spath.read_text())
        except ValueError as exc:
            raise InputError(f"{spath}: not valid JSON ({exc})") from exc
    run = Run(
        outdir=out,
        summary=summary,
        hits=read_table(hits_path),
        events=_read_optional(out / "events.parquet"),
        activity=_read_optional(out / "activity.csv"),
        failures=_read_optional(out / "failures.csv"),
    )
    if truth is None:
        tpath = find_truth(out, summary)
    elif truth is False:
        tpath = None
    else:
        tpath = Path(truth)  # type: ignore[arg-type]
        if not tpath.is_file():
            raise InputError(f"{tpath}: truth table not found")
    if tpath is not None:
        run.truth = read_table(tpath)
        run.truth_path = tpath
    if load is None:
        settings = summary.get("settings", {}) or {}
        rec = settings.get("load") if isinstance(settings, dict) else None
        if rec and Path(rec).is_file():
            load = rec
    if load is not None:
        lpath = Path(load)
        if not lpath.is_file():
            raise InputError(f"{lpath}: load curve not found")
        run.load = _load_curve(lpath)
        run.load_path = lpath
    return run
