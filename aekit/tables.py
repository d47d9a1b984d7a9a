"""Tables on disk: Parquet (default) or CSV, written atomically, read back with clear errors.

Every writer in aekit goes through :func:`atomic_path`: the data are written to a temporary
name in the target directory and renamed into place with :func:`os.replace`, so a crash or a
kill never leaves a half-written file at the target name (the rename is atomic on POSIX).

Parquet files keep run metadata (parameters, seed, library versions) as JSON in the schema's
key-value metadata under the key ``aekit``; :func:`read_table` returns it in
``DataFrame.attrs["metadata"]``. CSV has no place for it and keeps none.
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

import pandas as pd

from aekit.errors import InputError, OutputError, ParameterError

__all__ = [
    "atomic_path",
    "read_metadata",
    "read_table",
    "versions",
    "write_json",
    "write_table",
]

METADATA_KEY = b"aekit"
_FORMATS = {".parquet": "parquet", ".pq": "parquet", ".csv": "csv"}


@functools.lru_cache(maxsize=1)
def _versions() -> tuple[tuple[str, str], ...]:
    from importlib import metadata

    out = []
    for name in ("aekit", "numpy", "scipy", "pandas", "pyarrow", "obspy", "powerlaw", "vallenae"):
        try:
            out.append((name, metadata.version(name)))
        except metadata.PackageNotFoundError:
            continue
    return tuple(out)


def versions() -> dict[str, str]:
    """Versions of the libraries that shape results (recorded in every table's metadata).

    Looked up once per process (importlib.metadata costs ~25 ms per call).
    """
    return dict(_versions())


def _umask() -> int:
    # os.umask can only be read by setting it: do it once, at first use, not on every write
    global _UMASK
    if _UMASK is None:
        _UMASK = os.umask(0o022)
        os.umask(_UMASK)
    return _UMASK


_UMASK: int | None = None


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path next to ``target``; rename it onto ``target`` on success.

    On any exception (or KeyboardInterrupt) the temporary file is removed and ``target`` is
    left as it was: either absent or holding its previous complete content.
    """
    target = Path(target)
    parent = target.parent if str(target.parent) else Path(".")
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{parent}: cannot create output directory ({exc.strerror})") from exc
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=parent)
    os.close(fd)
    tmp_path = Path(tmp)
    # mkstemp creates 0600; give the result the mode an ordinary open() would (0666 & ~umask)
    os.chmod(tmp_path, 0o666 & ~_umask())
    try:
        yield tmp_path
        os.replace(tmp_path, target)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp_path.unlink()
        raise


def _format_of(path: Path, fmt: str | None) -> str:
    if fmt is not None:
        if fmt not in ("parquet", "csv"):
            raise ParameterError(f"format: expected 'parquet' or 'csv', got {fmt!r}")
        return fmt
    return _FORMATS.get(path.suffix.lower(), "parquet")


def _jsonable(obj: Any) -> Any:
    """Make numpy scalars, arrays, paths and infinities JSON-serialisable."""
    import math

    import numpy as np

    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return _jsonable(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return "inf" if obj > 0 else ("-inf" if obj < 0 else "nan")
    if isinstance(obj, (str, int, float, bool)) or obj is None:
        return obj
    return str(obj)


def write_table(
    df: pd.DataFrame,
    path: str | os.PathLike[str],
    *,
    metadata: Mapping[str, Any] | None = None,
    format: str | None = None,
) -> Path:
    """Write ``df`` atomically as Parquet (default) or CSV.

    Parameters
    ----------
    df : DataFrame
        The table. The index is not written.
    path : path-like
        Target file. ``.csv`` selects CSV, anything else Parquet, unless ``format`` is given.
    metadata : mapping, optional
        Run metadata (parameters, seed, ...); stored with the library versions as JSON in the
        Parquet key-value metadata. Ignored for CSV.
    format : {"parquet", "csv"}, optional
        Overrides the choice by extension.

    Returns
    -------
    Path
        The path written.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = Path(path)
    fmt = _format_of(path, format)
    with atomic_path(path) as tmp:
        if fmt == "csv":
            df.to_csv(tmp, index=False)
        else:
            table = pa.Table.from_pandas(df, preserve_index=False)
            meta = dict(table.schema.metadata or {})
            payload = {"versions": versions(), **_jsonable(dict(metadata or {}))}
            meta[METADATA_KEY] = json.dumps(payload, sort_keys=True).encode()
            pq.write_table(table.replace_schema_metadata(meta), tmp)
    return path


def write_json(obj: Any, path: str | os.PathLike[str]) -> Path:
    """Write ``obj`` as indented JSON, atomically (numpy types and infinities converted)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(_jsonable(obj), indent=2, sort_keys=False) + "\n")
    return path


def _check_file(path: Path) -> None:
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if path.is_dir():
        raise InputError(f"{path}: is a directory, expected a table file")
    if path.stat().st_size == 0:
        raise InputError(f"{path}: file is empty")


def read_metadata(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Return the aekit metadata stored in a Parquet file ({} for CSV or files without it)."""
    import pyarrow.parquet as pq

    path = Path(path)
    _check_file(path)
    if _format_of(path, None) == "csv":
        return {}
    try:
        schema = pq.read_schema(path)
    except Exception as exc:  # pyarrow raises several types for corrupt files
        raise InputError(f"{path}: not a readable Parquet file ({_short(exc)})") from exc
    raw = (schema.metadata or {}).get(METADATA_KEY)
    if raw is None:
        return {}
    try:
        return json.loads(raw)
    except ValueError as exc:
        raise InputError(f"{path}: aekit metadata is not valid JSON") from exc


def _short(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0][:200] if text else type(exc).__name__


def read_table(
    path: str | os.PathLike[str],
    *,
    columns: Iterable[str] | None = None,
    format: str | None = None,
) -> pd.DataFrame:
    """Read a Parquet or CSV table, checking that it exists, parses and has ``columns``.

    Parameters
    ----------
    path : path-like
        The file (format from the extension unless ``format`` is given).
    columns : iterable of str, optional
        Columns that must be present; a missing one raises :class:`InputError` naming it.
    format : {"parquet", "csv"}, optional

    Returns
    -------
    DataFrame
        With ``attrs["metadata"]`` holding the stored metadata (Parquet) or ``{}``.

    Raises
    ------
    InputError
        Missing, empty, truncated or malformed file, or missing columns.
    """
    import pyarrow.parquet as pq

    path = Path(path)
    _check_file(path)
    fmt = _format_of(path, format)
    meta: dict[str, Any] = {}
    if fmt == "csv":
        try:
            df = pd.read_csv(path)
        except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
            raise InputError(f"{path}: not a readable CSV table ({_short(exc)})") from exc
    else:
        try:
            table = pq.read_table(path)
        except Exception as exc:  # ArrowInvalid, OSError, ... for truncated or foreign files
            raise InputError(f"{path}: not a readable Parquet file ({_short(exc)})") from exc
        raw = (table.schema.metadata or {}).get(METADATA_KEY)
        if raw is not None:
            with contextlib.suppress(ValueError):
                meta = json.loads(raw)
        df = table.to_pandas()
    if columns is not None:
        missing = [c for c in columns if c not in df.columns]
        if missing:
            raise InputError(
                f"{path}: missing column(s) {', '.join(missing)} "
                f"(has {', '.join(map(str, df.columns[:12]))}{', ...' if df.shape[1] > 12 else ''})"
            )
    df.attrs["metadata"] = meta
    return df
