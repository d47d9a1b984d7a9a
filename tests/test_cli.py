"""The CLI frame: subcommands, help, version, one-line errors with exit code 2."""

from __future__ import annotations

import subprocess
import sys

import pytest

from aekit.cli import SUBCOMMANDS, main


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "aekit.cli", *args], capture_output=True, text=True, timeout=120
    )


def test_help_lists_the_seven_subcommands():
    out = _run("--help")
    assert out.returncode == 0
    for name in ("simulate", "curve", "synth", "process", "fit", "report", "demo"):
        assert name in out.stdout
    assert len(SUBCOMMANDS) == 7


@pytest.mark.parametrize("name", SUBCOMMANDS)
def test_every_subcommand_has_help(name, capsys):
    with pytest.raises(SystemExit) as info:
        main([name, "--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    assert "usage: aekit " + name in text
    assert "default" in text or name in ("report",)


def test_version():
    from aekit import __version__

    out = _run("--version")
    assert out.returncode == 0 and __version__ in out.stdout


def test_fit_missing_file_one_line_exit_2(tmp_path):
    out = _run("fit", str(tmp_path / "does-not-exist.parquet"), "--column", "x")
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1
    assert "does-not-exist.parquet" in lines[0]
    assert "Traceback" not in out.stderr


def test_debug_shows_traceback(tmp_path):
    out = _run("--debug", "fit", str(tmp_path / "nope.parquet"), "--column", "x")
    assert out.returncode != 0
    assert "Traceback" in out.stderr


def test_bad_option_value_exit_2():
    out = _run("process", "x", "-o", "y", "--window", "-3")
    assert out.returncode == 2
    assert "--window" in out.stderr
