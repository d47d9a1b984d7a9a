"""``aekit demo`` at reduced size, end to end, checked against the truth of the synthetic run."""

from __future__ import annotations

import contextlib
import io
import json
import re

import numpy as np
import pandas as pd
import pytest
from test_report import _Page

from aekit.cli import main
from aekit.report.demo import MAX_BYTES, SMALL_N0, dir_size


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo") / "demo-out"
    buf = io.StringIO()
    # in-process through the CLI entry point (a subprocess would add seconds of imports)
    with contextlib.redirect_stdout(buf):
        code = main(["demo", "-o", str(out), "--small", "--bootstrap", "20", "--seed", "5"])
    assert code == 0, buf.getvalue()[-3000:]
    return {"dir": out, "stdout": buf.getvalue(),
            "json": json.loads((out / "report.json").read_text())}


@pytest.mark.slow
def test_demo_progress_and_headline(demo):
    text = demo["stdout"]
    for k in range(1, 6):
        assert f"[{k}/5]" in text
    assert f"report: {demo['dir'] / 'report.html'}" in text
    m = re.search(r"amplitude exponent: ([0-9.]+) \+- ([0-9.]+) \[([0-9.]+), ([0-9.]+)\]; "
                  r"(consistent|NOT consistent) with delta = 1.15 \+- 0.05", text)
    assert m, text
    fit = demo["json"]["amplitude"]["fit"]
    assert float(m.group(1)) == pytest.approx(fit["alpha"], abs=5e-4)
    assert (m.group(5) == "consistent") == demo["json"]["amplitude"]["reference"]["consistent"]
    events = pd.read_parquet(demo["dir"] / "processed" / "events.parquet")
    assert f"events: {len(events)} " in text
    assert dir_size(demo["dir"]) < MAX_BYTES


@pytest.mark.slow
def test_demo_outputs_and_report_structure(demo):
    d = demo["dir"]
    for rel in ("catalog.parquet", "recordings/truth.parquet", "load_curve.csv",
                "processed/hits.parquet", "processed/summary.json", "report.html"):
        assert (d / rel).is_file(), rel
    page = _Page()
    page.feed((d / "report.html").read_text(encoding="utf-8"))
    assert {"run", "activity", "amplitude", "energy", "exponents", "waveforms", "truth"} <= set(
        page.sections)
    assert {"fig-activity", "fig-strain", "fig-amplitude", "fig-energy", "fig-exponents",
            "fig-waveforms", "fig-truth"} <= set(page.figures)
    assert page.external == []
    for src in page.figures.values():
        assert src.startswith("data:image/png;base64,") and len(src) > 10_000


@pytest.mark.slow
def test_demo_report_against_truth(demo):
    d, j = demo["dir"], demo["json"]
    catalog = pd.read_parquet(d / "catalog.parquet")
    truth = pd.read_parquet(d / "recordings" / "truth.parquet")
    hits = pd.read_parquet(d / "processed" / "hits.parquet")
    events = pd.read_parquet(d / "processed" / "events.parquet")
    # counts in the JSON are those of the tables
    c = j["run"]["counts"]
    assert c["hits"] == len(hits) and c["events"] == len(events) and c["failures"] == 0
    # the catalog of the reduced demo has the model's size: events per line ~ H_K (K = 87)
    # for fully loaded lines; at eps 0.1 with beta 0.01 nearly all lines are loaded
    assert 0.6 * 5.05 * SMALL_N0 < len(catalog) < 1.2 * 5.05 * SMALL_N0
    t = j["truth"]
    assert t["path"] == str(d / "recordings" / "truth.parquet")
    assert t["arrivals_true"] == len(truth)
    # every recorded true arrival is found as a hit, at the right time and amplitude
    assert t["matched_fraction"] > 0.95
    assert t["onset_error_us"]["median_abs"] < 2.0  # 2 µs = 10-20 samples at MHz rates
    # the demo calibrates the picker on the synthesizer's burst shape (20 us linear rise):
    # median / p90 absolute onset error 0.36 / 2.1 us without it, 0.06 / 0.31 us with it
    # (full demo, measured)
    assert t["onset_error_us"]["p90_abs"] < 0.8
    assert abs(t["onset_error_us"]["median"]) < 0.1
    assert 0.8 < t["amplitude_ratio"]["median"] < 1.25
    # events: as many found as true events were recorded (association may merge a few)
    assert abs(t["events_found"] - t["events_true"]) <= 0.1 * t["events_true"]
    # the fitted amplitude exponent agrees with the same fit of the true amplitudes
    e = t["exponent"]
    assert abs(e["z"]) < 3
    fit = j["amplitude"]["fit"]
    assert fit["ci_low"] <= fit["alpha"] <= fit["ci_high"]
    assert np.isfinite(fit["p_value"])
    assert j["strain"]["strain_max"] == pytest.approx(0.1, rel=0.06)
    assert len(j["waveforms"]) == 4
    for w in j["waveforms"]:
        # re-picked onset close to the true arrival (within 2 µs) when both are known
        if w["truth"] is not None and np.isfinite(w["pick"]):
            assert abs(w["pick"] - w["truth"]) < 2e-6 * w["fs"]
