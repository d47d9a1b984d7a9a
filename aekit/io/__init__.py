"""Reading and writing recorder files: :func:`read` (any ObsPy format plus Vallen ``.tradb``),
the ``.tradb`` ObsPy plugin (:mod:`aekit.io.tradb`) and checked writing (:mod:`aekit.io.write`)."""

from __future__ import annotations

from aekit.io.read import RECORDER_EXTENSIONS, detect_format, expand_paths, read
from aekit.io.write import compare_streams, is_roundtrip_safe, write

__all__ = [
    "RECORDER_EXTENSIONS",
    "compare_streams",
    "detect_format",
    "expand_paths",
    "is_roundtrip_safe",
    "read",
    "write",
]
