"""``aekit.process``: many recorder files to one set of hit / event / activity tables.

One task per recorder file (small files are grouped into one task on dask to amortise the
scheduling overhead); each file's hits go to their own part file under OUTDIR/parts/, written
atomically and named by a hash of the input and settings (:mod:`aekit.batch_parts`). Then the
parts are merged in time order, events and activity are computed on the merged hits, and
OUTDIR/hits.parquet, events.parquet, activity.csv, failures.csv and summary.json are written,
each atomically (temporary name + rename).

Guarantees
----------
- Resumable: a rerun with the same arguments skips every input whose part is complete and
  valid; since the merge always reads the parts from disk, the result is identical to an
  uninterrupted run. A kill at any moment leaves at most stray ``.*.tmp`` files (removed by
  the next complete run), never a half-written table under a final name.
- A failing input never stops the batch: it is retried ``retries`` times, then listed in
  failures.csv (file, error_type, message, attempts); the exit code is then 3.
- Results do not depend on the number of workers or on the order tasks finish: parts are
  computed per file by the same function, and the merge order is fixed (input order, then a
  stable sort by onset_ns, channel, file).

Only one run may write into an OUTDIR at a time.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from aekit import __version__
from aekit.batch_exec import Executor
from aekit.batch_parts import (
    clean_stale_tmp,
    merge_read_parts,
    part_is_valid,
    part_key,
    part_path,
    read_parts,
    write_part,
)
from aekit.batch_timebase import extent_ns, iso_ns, split_time_base
from aekit.errors import InputError, NotAvailableError, OutputError, ParameterError
from aekit.tables import versions, write_json, write_table
from aekit.windows import MAX_WINDOWS

__all__ = ["FAILURE_COLUMNS", "ProcessSummary", "detect_file", "expand_inputs", "process"]

FAILURE_COLUMNS = ("file", "error_type", "message", "attempts")

#: extensions picked up when a directory is given (explicit files are taken whatever their name)
RECORDER_EXTENSIONS = frozenset(
    {
        ".tradb", ".mseed", ".miniseed", ".msd", ".seed", ".sac", ".seg2", ".sg2", ".dat",
        ".wav", ".segy", ".sgy", ".su", ".gse", ".gse2", ".ascii", ".slist", ".tspair",
        ".sh", ".qhd", ".gcf", ".css", ".wfdisc", ".ah", ".knet", ".pickle", ".kinemetrics",
    }
)

# Grouping on dask: a task holds up to this many bytes of input, and there are at least
# _TASKS_PER_WORKER tasks per worker so that the load stays balanced.
_GROUP_BYTES = 32 * 2**20
_TASKS_PER_WORKER = 4

TaskFn = Callable[[str, Mapping[str, Any]], "tuple[pd.DataFrame, int | None]"]


@dataclass
class ProcessSummary:
    """What :func:`process` did.

    Attributes
    ----------
    n_files : int
        Input files in the batch.
    n_failed : int
        Inputs that failed after all attempts (listed in ``failures`` and failures.csv).
    n_hits, n_events : int
        Rows of the merged hits and events tables.
    outputs : dict
        Output name -> path written.
    failures : DataFrame
        Columns file, error_type, message, attempts.
    elapsed_s : float
        Wall time of the call, s.
    n_resumed : int
        Inputs whose valid part was found and reused.
    backend : str
        "local" (in-process) or "dask".
    """

    n_files: int
    n_failed: int
    n_hits: int
    n_events: int
    outputs: dict[str, str]
    failures: pd.DataFrame
    elapsed_s: float
    n_resumed: int = 0
    backend: str = "local"
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def exit_code(self) -> int:
        """0 when every input was processed, 3 when some failed."""
        return 3 if self.n_failed else 0

    def line(self) -> str:
        """One-line human summary."""
        resumed = f", {self.n_resumed} resumed" if self.n_resumed else ""
        return (
            f"{self.n_files} file(s) ({self.n_failed} failed{resumed}): {self.n_hits} hits, "
            f"{self.n_events} events in {self.elapsed_s:.1f} s [{self.backend}]"
        )


# --------------------------------------------------------------------------- inputs


def _abs(p: Path) -> Path:
    """Absolute and normalised ("a/../b" -> "b"), symlinks kept: the input's identity."""
    return Path(os.path.abspath(p))


def expand_inputs(inputs: str | os.PathLike[str] | Iterable[str | os.PathLike[str]]) -> list[Path]:
    """Absolute, de-duplicated, sorted list of recorder files from files and directories.

    Directories are searched recursively for files with a recorder extension (hidden files and
    directories skipped). A path that does not exist, or a directory without recorder files,
    raises :class:`InputError` (a usage error, not a per-file failure).
    """
    if isinstance(inputs, (str, os.PathLike)):
        inputs = [inputs]
    found: set[Path] = set()
    for item in inputs:
        p = Path(item)
        if p.is_dir():
            hits = [
                q
                for q in p.rglob("*")
                if q.is_file()
                and q.suffix.lower() in RECORDER_EXTENSIONS
                and not any(part.startswith(".") for part in q.relative_to(p).parts)
            ]
            if not hits:
                raise InputError(f"{p}: directory holds no recorder files")
            found.update(_abs(q) for q in hits)
        elif p.exists():
            found.add(_abs(p))
        else:
            raise InputError(f"{p}: no such file or directory")
    if not found:
        raise InputError("inputs: no recorder files given")
    return sorted(found, key=str)


# --------------------------------------------------------------------------- tasks


READ_OPTIONS: dict[str, Any] = {"dtype": None}


def detect_file(path: str, settings: Mapping[str, Any]) -> tuple[pd.DataFrame, int | None]:
    """Default task: ``aekit.read`` + ``aekit.detect_hits`` on one recorder file.

    Returns the hits and the file's acquisition start ``t0_ns`` (minimum ``t0_ns`` of its
    traces), which the merge uses as the run start candidate.
    """
    import aekit

    # the reader's own sample type: detect_hits measures integer counts without a float64
    # copy of every trace (same hits, bit for bit)
    stream = aekit.read(path, **READ_OPTIONS)
    if len(stream) == 0:
        raise InputError(f"{path}: no traces")
    t0s = []
    for tr in stream:
        ae = tr.stats.get("aekit") or {}
        t0 = ae.get("t0_ns", ae.get("start_ns"))
        t0s.append(int(t0) if t0 is not None else int(tr.stats.starttime.ns))
    t0_ns = min(t0s)
    hits = aekit.detect_hits(
        stream,
        picker=settings.get("picker"),
        threshold_db=settings.get("threshold_db"),
        picker_options=settings.get("picker_options"),
        run_t0_ns=t0_ns,
    )
    return hits, t0_ns


def _jsonable_options(options: Mapping[str, Any]) -> dict[str, Any]:
    try:
        return json.loads(json.dumps(dict(options), sort_keys=True))
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"picker_options: values must be JSON-able ({exc})") from None


def _task_name(task: TaskFn) -> str:
    return f"{getattr(task, '__module__', '?')}.{getattr(task, '__qualname__', repr(task))}"


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0][:300] if text else ""


def run_group(group: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Worker side: process each spec of a group (skip valid parts, retry failures)."""
    out = []
    for spec in group:
        part = Path(spec["part"])
        if part_is_valid(part, spec["key"]):
            out.append({"file": spec["file"], "status": "ok", "computed": False, "attempts": 0})
            continue
        task: TaskFn = spec["task"]
        attempts = 0
        last: BaseException | None = None
        for _ in range(1 + int(spec["retries"])):
            attempts += 1
            try:
                hits, t0_ns = task(spec["file"], spec["settings"])
                write_part(hits, part, key=spec["key"], file=spec["file"], t0_ns=t0_ns)
                last = None
                break
            except Exception as exc:  # any failure of one input is recorded, never fatal
                last = exc
        if last is None:
            out.append({"file": spec["file"], "status": "ok", "computed": True,
                        "attempts": attempts})
        else:
            out.append({"file": spec["file"], "status": "failed", "attempts": attempts,
                        "error_type": type(last).__name__, "message": _one_line(last)})
    return out


def _lost(spec: dict[str, Any], exc: BaseException) -> dict[str, Any]:
    """Result for an input whose task was lost twice (in its group, then alone)."""
    return {"file": spec["file"], "status": "failed", "attempts": 2,
            "error_type": type(exc).__name__,
            "message": f"its worker process died on every attempt ({_one_line(exc)})"[:300]}


def _groups(specs: list[dict[str, Any]], n_workers: int, dask: bool) -> list[list[dict]]:
    """Consecutive groups of specs: one per file in-process, size-bounded batches on dask."""
    if not dask:
        return [[s] for s in specs]
    max_files = max(1, math.ceil(len(specs) / (_TASKS_PER_WORKER * max(1, n_workers))))
    groups: list[list[dict]] = []
    cur: list[dict] = []
    size = 0
    for s in specs:
        if cur and (len(cur) >= max_files or size + s["size"] > _GROUP_BYTES):
            groups.append(cur)
            cur, size = [], 0
        cur.append(s)
        size += s["size"]
    if cur:
        groups.append(cur)
    return groups


# --------------------------------------------------------------------------- post-merge


def _events_and_activity(
    hits: pd.DataFrame, window: float, load: Any
) -> tuple[pd.DataFrame, pd.DataFrame]:
    try:
        from aekit.events import build_events
        from aekit.windows import activity as window_activity
        from aekit.windows import read_load_curve
    except ModuleNotFoundError as exc:
        raise NotAvailableError(
            f"events/activity: {exc.name} has not landed yet (the per-file parts are kept; "
            "rerun to resume)"
        ) from exc
    events = build_events(hits)
    load_curve = read_load_curve(load) if isinstance(load, (str, os.PathLike)) else load
    activity = window_activity(hits, events, window=window, load=load_curve)
    return events, activity


def _drop_far_off_inputs(specs: list[dict[str, Any]], parts: list[tuple[pd.DataFrame, Any]],
                         results: dict[str, dict[str, Any]], window: float) -> None:
    """Mark inputs whose times lie outside the batch's one time base as failed.

    A corrupted start date in one file would otherwise ask the activity step for ~1e8
    windows and stop the whole batch (see :mod:`aekit.batch_timebase`); its part stays on
    disk, so the file is dropped again, cheaply, by a rerun.
    """
    # one activity table spans at most MAX_WINDOWS windows (aekit.activity refuses more)
    extents = [extent_ns(df["onset_ns"].to_numpy() if "onset_ns" in df.columns and len(df)
                         else np.zeros(0, np.int64), t0) for df, t0 in parts]
    max_span_s = (MAX_WINDOWS - 1) * window  # the window holding the last hit counts too
    split = split_time_base(extents, max_span_s, names=[s["file"] for s in specs])
    n_kept = int(split.keep.sum())
    for s, ext, kept in zip(specs, extents, split.keep, strict=True):
        if kept:
            continue
        off_s = max(split.lo_ns - ext[0], ext[1] - split.hi_ns) / 1e9
        results[s["file"]] = {
            "file": s["file"], "status": "failed", "attempts": 1, "error_type": "InputError",
            "message": (
                f"{s['file']}: time base: its times ({iso_ns(ext[0])} to {iso_ns(ext[1])}) "
                f"lie {off_s:.3g} s outside the span of the other {n_kept} inputs, more than "
                f"{MAX_WINDOWS:.0e} activity windows of {window:g} s; a corrupted start time? "
                "(left out of the merge)"
            ),
        }


def _empty_events_activity() -> tuple[pd.DataFrame, pd.DataFrame]:
    events = pd.DataFrame(
        {c: pd.Series(dtype=d) for c, d in (
            ("event_id", "int64"), ("onset_ns", "int64"), ("onset_s", "float64"),
            ("n_channels", "int64"), ("first_channel", "int64"), ("channels", "object"),
            ("amplitude_v", "float64"), ("amplitude_db", "float64"), ("energy_eu", "float64"),
            ("crosstalk", "bool"))}
    )
    activity = pd.DataFrame(
        {c: pd.Series(dtype=d) for c, d in (
            ("window_start_s", "float64"), ("window_end_s", "float64"), ("n_hits", "int64"),
            ("n_events", "int64"), ("energy_eu", "float64"), ("cumulative_energy_eu", "float64"))}
    )
    return events, activity


# --------------------------------------------------------------------------- process


def process(
    inputs: str | os.PathLike[str] | Iterable[str | os.PathLike[str]],
    out_dir: str | os.PathLike[str],
    *,
    picker: str | None = None,
    threshold_db: float | None = None,
    picker_options: Mapping[str, Any] | None = None,
    window: float = 30.0,
    load: str | os.PathLike[str] | pd.DataFrame | None = None,
    workers: int = 1,
    scheduler: Any = None,
    scheduler_file: str | os.PathLike[str] | None = None,
    progress: bool | None = None,
    retries: int = 1,
    task: TaskFn | None = None,
    post: Callable[[pd.DataFrame, float, Any], tuple[pd.DataFrame, pd.DataFrame]] | None = None,
) -> ProcessSummary:
    """Process recorder files into hits, events and activity tables under ``out_dir``.

    Parameters
    ----------
    inputs : path or iterable of paths
        Recorder files (any format ``aekit.read`` opens) or directories (searched recursively).
    out_dir : path
        Output directory; receives hits.parquet, events.parquet, activity.csv, failures.csv,
        summary.json and the per-file parts under parts/.
    picker : str, optional
        Onset picker name (``aekit.pickers.PICKERS``); None uses the default picker.
    threshold_db : float, optional
        Hit threshold in dB_AE (re 1 uV); None uses the recorder's threshold.
    picker_options : mapping, optional
        Keyword options of the picker (``aekit.detect_hits(picker_options=...)``), e.g.
        ``{"burst": {"rise": 20e-6}}`` for the two-step picker on slowly rising bursts.
        JSON-able values only: they are part of each input's part key.
    window : float
        Activity window length, s.
    load : path or DataFrame, optional
        Load curve (CSV with time and displacement or strain, force) for the activity table.
    workers : int
        1 runs in-process without importing dask; N > 1 starts a local dask cluster of N
        single-threaded worker processes.
    scheduler : str or distributed.Client, optional
        Existing dask scheduler (address or client). ``DASK_SCHEDULER_ADDRESS`` is used when
        neither this nor ``scheduler_file`` is given and ``workers == 1``.
    scheduler_file : path, optional
        Scheduler file of an existing dask cluster.
    progress : bool, optional
        Progress bar on stderr; None shows it only on a terminal.
    retries : int
        Extra attempts for an input that raised (default 1: tried twice in all).
    task : callable, optional
        ``task(path, settings) -> (hits DataFrame, t0_ns)`` replacing :func:`detect_file`
        (a module-level function, so dask can ship it). For tests and custom chains.
    post : callable, optional
        ``post(hits, window, load) -> (events, activity)`` replacing ``aekit.build_events`` +
        ``aekit.activity``.

    Returns
    -------
    ProcessSummary
        Counts, outputs, failures and ``exit_code`` (0, or 3 when some inputs failed).

    Raises
    ------
    InputError
        An input path does not exist or a directory holds no recorder files.
    ParameterError
        Invalid window or retries, or dask is needed but not installed (extra ``dist``).
    OutputError
        ``out_dir`` cannot be created or written.
    """
    t_start = time.perf_counter()
    if not (isinstance(window, (int, float)) and window > 0 and math.isfinite(window)):
        raise ParameterError(f"window: must be a positive number of seconds, got {window!r}")
    if int(retries) < 0:
        raise ParameterError(f"retries: must be >= 0, got {retries}")
    task = detect_file if task is None else task
    post = _events_and_activity if post is None else post
    files = expand_inputs(inputs)
    out = Path(out_dir)
    parts_dir = out / "parts"
    settings: dict[str, Any] = {"picker": picker, "threshold_db": threshold_db}
    if picker_options:  # absent when not given: the part keys of plain runs stay as they were
        settings["picker_options"] = _jsonable_options(picker_options)
    executor = Executor(workers, scheduler, None if scheduler_file is None else str(scheduler_file),
                        progress)

    specs: list[dict[str, Any]] = []
    results: dict[str, dict[str, Any]] = {}
    for f in files:
        try:
            key = part_key(f, settings, _task_name(task))
            size = f.stat().st_size
        except OSError as exc:
            results[str(f)] = {"file": str(f), "status": "failed", "attempts": 1,
                               "error_type": type(exc).__name__, "message": _one_line(exc)}
            continue
        specs.append({"file": str(f), "key": key, "part": str(part_path(parts_dir, key)),
                      "size": size, "settings": settings, "task": task, "retries": int(retries)})
    try:
        parts_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{parts_dir}: cannot create output directory ({exc.strerror})") from exc
    todo = []
    for s in specs:
        if part_is_valid(s["part"], s["key"]):  # resume: complete part of this very input
            results[s["file"]] = {"file": s["file"], "status": "ok", "computed": False}
        else:
            todo.append(s)
    if todo:
        groups = _groups(todo, executor.workers, executor.backend == "dask")
        for r in executor.run(run_group, groups, _lost, unit="file", desc="aekit process"):
            results[r["file"]] = r
    n_resumed = sum(1 for r in results.values() if r["status"] == "ok" and not r["computed"])

    ok_specs = [s for s in specs if results[s["file"]]["status"] == "ok"]
    parts = read_parts([s["part"] for s in ok_specs])
    _drop_far_off_inputs(ok_specs, parts, results, window)
    parts = [p for s, p in zip(ok_specs, parts, strict=True)
             if results[s["file"]]["status"] == "ok"]
    failed = [results[str(f)] for f in files if results[str(f)]["status"] != "ok"]
    failures = pd.DataFrame(
        {
            "file": pd.Series([r["file"] for r in failed], dtype=object),
            "error_type": pd.Series([r.get("error_type", "") for r in failed], dtype=object),
            "message": pd.Series([r.get("message", "") for r in failed], dtype=object),
            "attempts": pd.Series([int(r.get("attempts", 0)) for r in failed], dtype="int64"),
        }
    )

    hits, run_t0_ns = merge_read_parts(parts)
    if len(hits) == 0:
        try:
            events, activity = post(hits, window, load)
        except Exception:  # empty-table corner cases of the event/window code are not fatal
            events, activity = _empty_events_activity()
    else:
        events, activity = post(hits, window, load)

    meta = {
        "inputs": [str(f) for f in files],
        "settings": {**settings, "window": window,
                     "load": None if load is None or isinstance(load, pd.DataFrame) else str(load)},
        "run_t0_ns": run_t0_ns,
    }
    outputs = {
        "hits": str(write_table(hits, out / "hits.parquet", metadata=meta)),
        "events": str(write_table(events, out / "events.parquet", metadata=meta)),
        "activity": str(write_table(activity, out / "activity.csv")),
        "failures": str(write_table(failures, out / "failures.csv")),
    }
    clean_stale_tmp(parts_dir)
    elapsed = time.perf_counter() - t_start
    summary = ProcessSummary(
        n_files=len(files),
        n_failed=len(failed),
        n_hits=len(hits),
        n_events=len(events),
        outputs=outputs,
        failures=failures,
        elapsed_s=elapsed,
        n_resumed=n_resumed,
        backend=executor.backend,
        settings=meta["settings"],
    )
    vers = versions()
    if executor.dask_version:
        vers["distributed"] = executor.dask_version
    outputs["summary"] = str(out / "summary.json")
    write_json(
        {
            "aekit": __version__,
            "inputs": meta["inputs"],
            "settings": meta["settings"],
            "run_t0_ns": run_t0_ns,
            "backend": executor.backend,
            "workers": executor.cluster_workers or executor.workers,
            "versions": vers,
            "counts": {"files": len(files), "failed": len(failed), "resumed": n_resumed,
                       "hits": len(hits), "events": len(events), "windows": len(activity)},
            "failures": failures.to_dict(orient="records"),
            "outputs": outputs,
            "elapsed_s": elapsed,
        },
        out / "summary.json",
    )
    return summary
