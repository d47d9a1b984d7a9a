"""Shared by the batch tests: the stand-in chain run and the byte-for-byte output check."""

from __future__ import annotations

from pathlib import Path

from aekit.batch import process
from aekit.batch_testing import simple_post, threshold_hits

#: the tables a complete run writes (summary.json differs by design: elapsed time, backend)
OUTPUTS = ("hits.parquet", "events.parquet", "activity.csv", "failures.csv")


def run_stand_in(inputs, out, **kw):
    """``aekit.process`` with the fast stand-in task and post step, no progress bar."""
    kw.setdefault("task", threshold_hits)
    kw.setdefault("post", simple_post)
    kw.setdefault("window", 0.01)
    kw.setdefault("progress", False)
    return process(inputs, out, **kw)


def assert_same_outputs(a: Path, b: Path) -> None:
    """The output tables of two runs are identical, byte for byte."""
    for name in OUTPUTS:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
