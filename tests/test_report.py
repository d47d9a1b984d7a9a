"""aekit.report on a hand-made run with known answers (see test_report_fixtures.py)."""

from __future__ import annotations

import base64
import io
import json
import sys
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from test_report_fixtures import (
    ALPHA,
    HI,
    LO,
    N_EVENTS,
    N_MISSED,
    ONSET_SHIFT_NS,
    make_run,
    truncated_power_law,
)

import aekit
from aekit.errors import InputError, OutputError
from aekit.report import analysis, figures, load_run

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
EXPECTED_FIGURES = {"activity", "strain", "amplitude", "energy", "exponents", "waveforms",
                    "truth"}
EXPECTED_SECTIONS = {"run", "activity", "amplitude", "energy", "exponents", "waveforms", "truth"}


class _Page(HTMLParser):
    """Collects the tags, ids, images and external references of a page."""

    def __init__(self) -> None:
        super().__init__()
        self.tags: list[str] = []
        self.sections: list[str] = []
        self.figures: dict[str, str] = {}
        self.external: list[str] = []
        self._figure: str | None = None
        self.title = ""
        self._in_title = False

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.append(tag)
        if tag == "section":
            self.sections.append(a.get("id", ""))
        if tag == "figure":
            self._figure = a.get("id", "")
        if tag == "img":
            self.figures[self._figure or ""] = a.get("src", "")
        if tag == "title":
            self._in_title = True
        for key in ("src", "href"):
            v = a.get(key) or ""
            if v and not v.startswith(("data:", "#")):
                self.external.append(v)

    def handle_endtag(self, tag):
        if tag == "figure":
            self._figure = None
        if tag == "title":
            self._in_title = False

    def handle_data(self, data):
        if self._in_title:
            self.title += data


def _png_pixels(data: bytes) -> np.ndarray:
    import matplotlib.image as mpimg

    return mpimg.imread(io.BytesIO(data), format="png")


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    root = tmp_path_factory.mktemp("report")
    out = make_run(root, with_load=True)
    html = root / "site" / "report.html"
    from aekit.cli import main

    # through the CLI, so that the command is tested on the full report
    assert main(["report", str(out), "-o", str(html), "--bootstrap", "50", "--seed", "3"]) == 0
    return {"root": root, "out": out, "html": html,
            "json": json.loads((root / "site" / "report.json").read_text())}


@pytest.mark.slow  # builds a full report (module fixture) in ~10 s
def test_html_structure_every_figure_present_and_non_empty(report):
    text = report["html"].read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>")
    page = _Page()
    page.feed(text)
    assert "aekit report" in page.title
    assert set(page.sections) >= EXPECTED_SECTIONS
    assert page.external == []  # opens offline: no external resources
    assert "<script" not in text and "<link" not in text
    assert set(page.figures) == {f"fig-{n}" for n in EXPECTED_FIGURES}
    for name in EXPECTED_FIGURES:
        src = page.figures[f"fig-{name}"]
        assert src.startswith("data:image/png;base64,")
        data = base64.b64decode(src.split(",", 1)[1])
        assert data[:8] == PNG_MAGIC
        # the PNG next to the HTML is the same picture
        on_disk = report["html"].parent / f"report_{name}.png"
        assert on_disk.read_bytes() == data
        px = _png_pixels(data)
        assert px.shape[0] > 200 and px.shape[1] > 400
        # not blank: a drawn figure has ink (non-white pixels) and contrast
        ink = (px[..., :3] < 0.9).any(axis=-1).mean()
        assert 0.01 < ink < 0.9 and px[..., :3].std() > 0.05, name
    assert report["json"]["figures"] == {n: f"report_{n}.png" for n in EXPECTED_FIGURES}


@pytest.mark.slow  # builds a full report (module fixture) in ~10 s
def test_json_run_counts_and_activity(report):
    j = report["json"]
    c = j["run"]["counts"]
    hits = pd.read_parquet(report["out"] / "hits.parquet")
    assert c == {"files": 2, "hits": len(hits), "events": N_EVENTS, "failures": 1}
    assert j["run"]["failures"][0]["error"] == "not a Vallen .tradb"
    assert j["activity"]["windows"] == 10
    assert j["activity"]["window_s"] == 30.0
    assert j["activity"]["total_energy_eu"] == pytest.approx(hits["energy_eu"].sum(), rel=1e-12)
    assert j["strain"]["strain_max"] == pytest.approx(0.05)


@pytest.mark.slow  # builds a full report (module fixture) in ~10 s
def test_json_truth_comparison_known_answers(report):
    t = report["json"]["truth"]
    hits = pd.read_parquet(report["out"] / "hits.parquet")
    assert t["arrivals_recorded"] == len(hits) + N_MISSED
    assert t["arrivals_matched"] == len(hits)
    assert t["hits_unmatched"] == 0
    assert t["onset_error_us"]["median"] == pytest.approx(ONSET_SHIFT_NS / 1e3)
    assert t["onset_error_us"]["p90_abs"] == pytest.approx(ONSET_SHIFT_NS / 1e3)
    assert t["amplitude_ratio"]["median"] == pytest.approx(1.02)
    assert t["events_true"] == N_EVENTS and t["events_found"] == N_EVENTS


@pytest.mark.slow  # builds a full report (module fixture) in ~10 s
def test_amplitude_exponent_recovered(report):
    """Event amplitudes are a 1.15 power law on two decades: the fit must find it."""
    a = report["json"]["amplitude"]
    assert a["table"] == "events" and a["n_values"] == N_EVENTS
    fit = a["fit"]
    assert fit is not None, a.get("error")
    assert fit["ci_low"] < fit["alpha"] < fit["ci_high"]
    # theory: sigma ~ 0.761 / sqrt(n) for delta = 1.15 on two decades (spec powerlaw.md)
    assert fit["sigma"] == pytest.approx(0.761 / np.sqrt(fit["n_tail"]), rel=0.35)
    assert abs(fit["alpha"] - ALPHA) < 4 * fit["sigma"]
    ref = a["reference"]
    assert ref["delta"] == 1.15 and ref["err"] == 0.05
    assert ref["consistent"] is True
    assert a["comparison"]["reason"]
    # energy = 1e6 A^2: exponent (delta + 1) / 2 for the same events
    e = report["json"]["energy"]["fit"]
    assert abs(e["alpha"] - (ALPHA + 1) / 2) < 4 * e["sigma"] + 0.02
    # ... which is the energy's reference: (1.15 + 1) / 2 = 1.075 +- 0.025
    eref = report["json"]["energy"]["reference"]
    assert eref["delta"] == pytest.approx(1.075) and eref["err"] == pytest.approx(0.025)


@pytest.mark.slow  # builds a full report (module fixture) in ~10 s
def test_waveforms_read_back_and_picked(report):
    waves = report["json"]["waveforms"]
    assert len(waves) == 4
    for w in waves:
        assert w["fs"] == 5e6
        assert w["hit_onset"] == 500.0
        # Vallen records trigger at the end of their 500-sample pretrigger
        assert np.isfinite(w["pick"]) and abs(w["pick"] - 500) < 150
        assert 0.0 <= w["pick_quality"] <= 1.0
        assert w["truth"] == pytest.approx(w["hit_onset"] - ONSET_SHIFT_NS * 5e6 / 1e9, abs=1e-6)


@pytest.mark.slow  # builds a full report (module fixture) in ~10 s
def test_words_in_html(report):
    text = report["html"].read_text(encoding="utf-8")
    fit = report["json"]["amplitude"]["fit"]
    assert f"{fit['alpha']:.3f}" in text
    assert "δ = 1.15 ± 0.05" in text
    assert "Goodness of fit" in text and "Model comparison" in text
    assert "not a Vallen .tradb" in text  # the failure is listed


@pytest.mark.slow  # builds a full report (module fixture) in ~10 s
def test_truth_found_next_to_inputs_or_ignored(tmp_path):
    out = make_run(tmp_path, with_truth=True)
    run = load_run(out)
    assert run.truth_path == tmp_path / "recordings" / "truth.parquet"
    assert load_run(out, truth=False).truth is None
    out2 = make_run(tmp_path / "b", with_truth=False)
    assert load_run(out2).truth is None
    html = tmp_path / "nt.html"
    # untruncated fit of truncated data: fast, and the fit's warning must reach the page
    aekit.write_report(out2, html, bootstrap=0, n_waveforms=0,
                       fit_options={"xmin": None, "xmax": None})
    text = html.read_text()
    assert "Fit warning" in text and "upper-truncated" in text
    j = json.loads((tmp_path / "nt.json").read_text())
    assert any("upper-truncated" in w for w in j["amplitude"]["warnings"])
    page = _Page()
    page.feed(html.read_text())
    assert "truth" not in page.sections and "strain" not in page.sections
    assert {"fig-activity", "fig-amplitude", "fig-energy", "fig-exponents"} <= set(page.figures)


def test_match_truth_nearest_hit_same_channel_within_tolerance():
    hits = pd.DataFrame({"channel": [1, 1, 2, 2], "onset_ns": [1_000, 5_000, 1_100, 900_000],
                         "amplitude_v": [1.0, 2.0, 3.0, 4.0]})
    truth = pd.DataFrame({"event_id": [0, 1, 0, 2, 3], "channel": [1, 1, 2, 2, 3],
                          "arrival_ns": [1_200, 4_000, 1_000, 500_000, 1_000],
                          "amplitude_v": [1.0, 2.0, 3.0, 4.0, 5.0]})
    m = analysis.match_truth(hits, truth, tolerance_s=2e-6)
    assert m["hit_index"].tolist() == [0, 1, 2, -1, -1]
    assert m["onset_error_ns"].tolist() == [-200, 1_000, 100, 0, 0]
    assert np.isnan(m["amplitude_v"].iloc[3])


def test_log_binned_density_slope_and_mass():
    rng = np.random.default_rng(11)
    x = truncated_power_law(rng, 200_000, 1.5, LO, HI)
    c, d, n = figures.log_binned_density(x, per_decade=8)
    assert n.sum() == x.size
    slope = np.polyfit(np.log(c), np.log(d), 1)[0]
    # log-binned density of a pure power law has the law's slope (bins are geometric)
    assert slope == pytest.approx(-1.5, abs=0.03)


def test_fit_column_drops_bad_values_and_records_errors():
    df = pd.DataFrame({"a": [np.nan, 0.0, -1.0, np.inf, 2.0, 3.0]})
    res = analysis.fit_column(df, "a", compare=False)
    assert res.dropped == 4 and res.values.tolist() == [2.0, 3.0]
    assert res.fit is None and res.error  # two values: no fit, a reason instead
    missing = analysis.fit_column(df, "nope")
    assert missing.fit is None and "nope" in missing.error


def test_errors_name_the_path(tmp_path):
    with pytest.raises(InputError, match="not a directory"):
        aekit.write_report(tmp_path / "nowhere", tmp_path / "r.html")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match=r"hits\.parquet"):
        aekit.write_report(tmp_path / "empty", tmp_path / "r.html")
    out = make_run(tmp_path / "run", with_truth=False)
    with pytest.raises(OutputError, match=r"\.html"):
        aekit.write_report(out, tmp_path / "r.pdf")
    with pytest.raises(InputError, match="truth table not found"):
        aekit.write_report(out, tmp_path / "r.html", truth=tmp_path / "missing.parquet")


def test_cli_report_errors(tmp_path, capsys):
    from aekit.cli import main

    html = tmp_path / "cli.html"
    assert main(["report", str(tmp_path / "x"), "-o", str(html)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and str(tmp_path / "x") in err
    assert main(["report", str(tmp_path), "-o", str(html), "--waveforms", "-1"]) == 2
    assert "--waveforms" in capsys.readouterr().err
    assert not html.exists()


def test_log_binned_density_discrete_is_probability_per_integer():
    """D(s) = 1/(s H_K) on 1..K: the binned mass per integer follows it, s = 1 included."""
    K, n = 100, 200_000
    s = np.arange(1, K + 1)
    p = (1.0 / s) / np.sum(1.0 / s)
    x = np.random.default_rng(5).choice(s, size=n, p=p).astype(float)
    c, d, cnt = figures.log_binned_density(x, discrete=True)
    assert cnt.sum() == n
    assert c[0] == 1.0 and d[0] == pytest.approx(p[0], rel=0.02)
    u, ge = figures.empirical_ccdf(x)
    assert ge[0] == 1.0 and u[0] == 1.0
    assert ge[-1] == pytest.approx(np.mean(x == K))
    # CCDF at s = 10 is the tail mass of the law
    assert ge[u == 10][0] == pytest.approx(p[9:].sum(), abs=4 * np.sqrt(p[9:].sum() / n))


def _run_example(name: str, *args: str) -> None:
    import runpy

    script = Path(__file__).parent.parent / "examples" / name
    old = sys.argv
    sys.argv = [str(script), *args]
    try:
        runpy.run_path(str(script), run_name="__main__")
    finally:
        sys.argv = old


@pytest.mark.slow  # builds a full report (module fixture) in ~10 s
def test_examples_fit_column_and_figures(report, tmp_path, capsys):
    out = report["out"]
    _run_example("fit_column.py", str(out / "events.parquet"), "amplitude_v", "--unit", "V",
                 "--bootstrap", "0", "--png", str(tmp_path / "fit.png"))
    text = capsys.readouterr().out
    alpha = report["json"]["amplitude"]["fit"]["alpha"]
    assert f"alpha = {alpha:.4f}" in text  # same fit as the report's
    assert (tmp_path / "fit.png").read_bytes()[:8] == PNG_MAGIC
    _run_example("activity_and_amplitudes.py", str(out), "--prefix", str(tmp_path / "ex"))
    assert "amplitude exponent" in capsys.readouterr().out
    for name in ("ex_activity.png", "ex_amplitude.png"):
        assert (tmp_path / name).stat().st_size > 20_000
