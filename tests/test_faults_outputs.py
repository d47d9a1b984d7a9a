"""Issue 10: paths from inputs cannot write outside OUTDIR (aekit.safety, aekit.process)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import faults_util as fu
import pytest

import aekit
from aekit.errors import OutputError
from aekit.safety import safe_output_path


def test_safe_output_path_accepts_names_inside(tmp_path):
    out = tmp_path / "out"
    assert safe_output_path(out, "hits.parquet") == out / "hits.parquet"
    assert safe_output_path(out, "parts/a.parquet") == out / "parts" / "a.parquet"
    assert safe_output_path(out, "a/../b.csv") == out / "a/../b.csv"  # stays inside


@pytest.mark.parametrize("name", ["../escape.csv", "a/../../escape.csv", "/etc/passwd",
                                  "", ".", "..", "bad\x00name"])
def test_safe_output_path_refuses_escapes(tmp_path, name):
    with pytest.raises(OutputError) as e:
        safe_output_path(tmp_path / "out", name)
    assert str(tmp_path / "out") in str(e.value)


def test_safe_output_path_refuses_a_planted_symlink(tmp_path):
    out, elsewhere = tmp_path / "out", tmp_path / "elsewhere"
    out.mkdir()
    elsewhere.mkdir()
    os.symlink(elsewhere, out / "sub")
    with pytest.raises(OutputError, match="escapes"):
        safe_output_path(out, "sub/x.parquet")


def _files(root: Path) -> set[Path]:
    return {p for p in root.rglob("*") if p.is_file() or p.is_symlink()}


def test_process_writes_only_inside_outdir(tmp_path):
    # input names that look like paths must not steer where outputs go
    src = tmp_path / "in" / "deep"
    src.mkdir(parents=True)
    files = [fu.write_valid("SAC", src / name)
             for name in ("..%2F..%2Fevil.sac", "-o ..sac", "..sac")]  # explicit: dot-files
    out = tmp_path / "work" / "out"
    before = _files(tmp_path)
    s = aekit.process(files, out, retries=0)
    assert s.n_failed == 0 and s.n_hits == 3
    new = _files(tmp_path) - before
    assert new and all(out in p.parents for p in new), sorted(map(str, new))


def test_symlink_planted_at_an_output_name_is_replaced_not_followed(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    os.symlink(victim, out / "hits.parquet")
    src = tmp_path / "in"
    src.mkdir()
    shutil.copy(fu.DATA / "sample.tradb", src / "a.tradb")
    aekit.process(src, out, retries=0)
    assert victim.read_text() == "keep me"  # atomic rename replaced the link itself
    assert not (out / "hits.parquet").is_symlink()
    assert len(aekit.read_table(out / "hits.parquet")) == 4
