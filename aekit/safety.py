"""Guards for untrusted inputs: output names that cannot escape OUTDIR.

Names of output files are sometimes derived from inputs (a recorder file's stem, a record id, a
catalog column). Such a name must never reach outside the output directory: ``../x``, an
absolute path, a NUL byte or a symlink that points elsewhere are refused with
:class:`~aekit.errors.OutputError`.
"""

from __future__ import annotations

import os
from pathlib import Path

from aekit.errors import OutputError

__all__ = ["safe_output_path"]


def safe_output_path(out_dir: str | os.PathLike[str], name: str | os.PathLike[str]) -> Path:
    """``out_dir / name`` after checking that it stays inside ``out_dir``.

    Parameters
    ----------
    out_dir : path-like
        The output directory (need not exist yet).
    name : str or path-like
        A relative file name, possibly with sub-directories, possibly derived from an input.

    Returns
    -------
    Path
        The joined path (not resolved, so the caller sees the name it asked for).

    Raises
    ------
    OutputError
        ``name`` is empty, absolute, holds a NUL byte, or resolves (``..``, symlinks)
        outside ``out_dir``.
    """
    text = os.fspath(name)
    if not text or text in (".", ".."):
        raise OutputError(f"{out_dir}: output name {text!r} is not a file name")
    if "\x00" in text:
        raise OutputError(f"{out_dir}: output name {text!r} holds a NUL byte")
    rel = Path(text)
    if rel.is_absolute() or rel.drive:
        raise OutputError(f"{out_dir}: output name {text!r} is absolute; expected a relative name")
    base = Path(out_dir).resolve()
    # resolve() follows symlinks already present (a planted OUTDIR/sub -> /etc is caught)
    target = (base / rel).resolve()
    if target != base and base not in target.parents:
        raise OutputError(f"{out_dir}: output name {text!r} escapes the output directory")
    return Path(out_dir) / rel

