"""Part files of a batch: one hits table per input file under OUTDIR/parts/, and their merge.

A part is named by a hash of (absolute input path, size, mtime in ns, settings, task, aekit
version), so a rerun with the same arguments finds it and an edited input or changed setting
never reuses a stale one. Parts are written with :func:`aekit.tables.write_table` (temporary
name + atomic rename): a part that exists under its final name is complete. Its Parquet metadata
repeats the key, so a part is valid only when the footer reads and the key matches.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from aekit import __version__
from aekit.errors import InputError
from aekit.tables import METADATA_KEY, atomic_path, read_metadata, read_table

__all__ = [
    "HIT_ORDER",
    "PART_FORMAT",
    "clean_stale_tmp",
    "merge_parts",
    "merge_read_parts",
    "part_is_valid",
    "part_key",
    "part_path",
    "read_parts",
    "write_part",
]

PART_FORMAT = 1
#: merge order of the hits table (stable sort; ties keep file order, then in-file order)
HIT_ORDER = ("onset_ns", "channel", "file")


def part_key(path: str | os.PathLike[str], settings: Mapping[str, Any], task_name: str) -> str:
    """SHA-256 hex key of one input under these settings (raises OSError if it vanished)."""
    p = Path(path)
    st = p.stat()
    ident = {
        "format": PART_FORMAT,
        "path": str(p),
        "size": int(st.st_size),
        "mtime_ns": int(st.st_mtime_ns),
        "settings": dict(settings),
        "task": task_name,
        "aekit": __version__,
    }
    return hashlib.sha256(json.dumps(ident, sort_keys=True, default=str).encode()).hexdigest()


def part_path(parts_dir: str | os.PathLike[str], key: str) -> Path:
    """Where the part of ``key`` lives (first 24 hex digits: 96 bits, collisions negligible)."""
    return Path(parts_dir) / f"{key[:24]}.parquet"


def part_is_valid(path: str | os.PathLike[str], key: str) -> bool:
    """True when ``path`` is a complete part written for ``key``."""
    try:
        meta = read_metadata(path)
    except InputError:
        return False
    part = meta.get("part")
    return isinstance(part, dict) and part.get("key") == key


def write_part(
    hits: pd.DataFrame, path: str | os.PathLike[str], *, key: str, file: str, t0_ns: int | None
) -> Path:
    """Write one input's hits atomically, with the key, input and its t0 in the metadata.

    Not :func:`aekit.tables.write_table`: that stamps library versions into every file, and
    looking them up costs ~25 ms per call (importlib.metadata), more than a small file's whole
    processing. Parts are internal; the merged tables and summary.json carry the versions.
    The metadata sits under the same key, so :func:`aekit.tables.read_table` reads parts.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    payload = {
        "part": {
            "key": key,
            "file": file,
            "t0_ns": None if t0_ns is None else int(t0_ns),
            "n_hits": len(hits),
        }
    }
    path = Path(path)
    with atomic_path(path) as tmp:
        table = pa.Table.from_pandas(hits.reset_index(drop=True), preserve_index=False)
        meta = dict(table.schema.metadata or {})
        meta[METADATA_KEY] = json.dumps(payload, sort_keys=True).encode()
        pq.write_table(table.replace_schema_metadata(meta), tmp)
    return path


def _concat(frames: list[pd.DataFrame]) -> pd.DataFrame:
    nonempty = [f for f in frames if len(f)]
    if not nonempty:
        return frames[0].iloc[0:0].copy() if frames else pd.DataFrame()
    if len(nonempty) == 1:
        return nonempty[0].copy()
    return pd.concat(nonempty, ignore_index=True)


def read_parts(paths: Sequence[str | os.PathLike[str]]) -> list[tuple[pd.DataFrame, int | None]]:
    """Read parts (in the order given): per part its hits and its input's start ``t0_ns``."""
    out = []
    for p in paths:
        df = read_table(p)
        t0 = (df.attrs.get("metadata", {}).get("part") or {}).get("t0_ns")
        df.attrs = {}
        out.append((df, None if t0 is None else int(t0)))
    return out


def merge_read_parts(parts: Sequence[tuple[pd.DataFrame, int | None]]
                     ) -> tuple[pd.DataFrame, int | None]:
    """Merge parts from :func:`read_parts` into one time-ordered hits table (see merge_parts)."""
    t0s = [t0 for _, t0 in parts if t0 is not None]
    hits = _concat([df for df, _ in parts])
    run_t0 = min(t0s) if t0s else None
    if len(hits) and "onset_ns" in hits.columns:
        if run_t0 is not None:
            ns = hits["onset_ns"].to_numpy(dtype=np.int64)
            # integer difference first: exact at any absolute epoch
            hits["onset_s"] = (ns - np.int64(run_t0)) / 1e9
        order = [c for c in HIT_ORDER if c in hits.columns]
        hits = hits.sort_values(order, kind="stable", ignore_index=True)
    return hits, run_t0


def merge_parts(paths: Sequence[str | os.PathLike[str]]) -> tuple[pd.DataFrame, int | None]:
    """Concatenate parts (given in input order) and sort them into time order.

    Returns the merged hits and the run start ``run_t0_ns`` (minimum t0 over the parts, or
    None). ``onset_s`` is recomputed against the run start, as the time convention asks:
    ``onset_s = (onset_ns - run_t0_ns) / 1e9``, so it is the same whatever the file split.
    """
    return merge_read_parts(read_parts(paths))


def clean_stale_tmp(directory: str | os.PathLike[str]) -> int:
    """Remove temporary files left in ``directory`` by writes that were killed; return count.

    Call only when no task of this run can still be writing there.
    """
    n = 0
    d = Path(directory)
    if not d.is_dir():
        return 0
    for p in d.glob(".*.tmp"):
        try:
            p.unlink()
            n += 1
        except OSError:
            continue
    return n
