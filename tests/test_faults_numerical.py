"""Issue 10: numerical faults are reported (NumericalError / FitError), never propagated.

Overflow of a^K, a runaway K = inf line, fits that cannot converge (all-equal data, an empty
or too small tail, invalid values), and a saturated channel flagged on its hit, not dropped.
"""

from __future__ import annotations

import math

import faults_util as fu
import numpy as np
import pandas as pd
import pytest

import aekit
import cdm
from aekit.cli import main
from aekit.errors import FitError, NumericalError

# a^K = 1.5^100000 = exp(40546): far beyond float64 (exp(709.8))
HUGE = cdm.Params.preset("paper", K=100_000, a=1.5, q=1.5, beta=0.0)


def test_overflow_of_a_to_the_K_is_reported():
    eps = np.array([0.01, 0.1, 1.0])
    for f in (lambda: cdm.sigma(HUGE, eps, form="fixed"), lambda: cdm.hardening(HUGE, eps),
              lambda: cdm.force(HUGE, eps, form="fixed")):
        with pytest.raises(NumericalError, match="overflow") as e:
            f()
        assert "K = 100000" in str(e.value) and "log_sigma" in str(e.value)
    # the log form stays finite and reaches K ln a at full restructuring
    ls = cdm.log_sigma(HUGE, eps)
    assert np.all(np.isfinite(ls))
    assert ls[-1] == pytest.approx(HUGE.alpha * math.log(1.0) + 100_000 * math.log(1.5),
                                   rel=1e-9)


def test_overflow_with_gradual_creation_is_not_nan():
    # before the fix the convolution of inf gave NaN silently
    with pytest.raises(NumericalError):
        cdm.sigma(HUGE.replace(beta=0.01), [0.05, 0.1], form="full")


def test_no_false_alarm_where_the_law_is_finite():
    p = cdm.Params.preset("paper")
    s = cdm.sigma(p, np.linspace(0.0, 0.2, 50))
    assert np.all(np.isfinite(s)) and np.all(np.diff(s) >= 0)
    # K = inf: +inf beyond eps_c is the right answer, not an overflow
    pinf = p.replace(K=math.inf, beta=0.0)
    ec = cdm.eps_c(pinf)
    assert np.isinf(cdm.sigma(pinf, [1.001 * ec], form="fixed")).all()


def test_runaway_line_with_K_inf_is_reported():
    p = cdm.Params.preset("paper", N0=200, K=math.inf)
    with pytest.raises(NumericalError, match=r"eps_c|finite K"):
        cdm.simulate(p, 0.2, seed=1)


def test_huge_K_sizes_do_not_overflow_the_geometric_sampler():
    # the spec's pitfall: integer geometric draws overflow for tiny success probabilities
    c = cdm.simulate(cdm.Params.preset("paper", N0=200, K=10**12), 0.5, seed=1)
    s = c["s"].to_numpy()
    assert s.dtype == np.int64 and s.min() >= 1 and s.max() <= 10**12
    assert np.all(np.isfinite(c["eps"]))


def test_no_divergence_without_stiffening():
    with pytest.raises(NumericalError, match="a <= 1"):
        cdm.divergence_prefactor(cdm.Params.preset("paper", a=1.0, q=1.0))


# ----------------------------------------------------------------------------- fits
@pytest.mark.parametrize(
    "x,kw,needle",
    [
        ([], {}, "no data"),
        ([2.0] * 50, {}, "equal"),
        ([10.0] * 50, {"xmin": 1.0, "xmax": 10.0}, "equal"),
        (np.arange(1.0, 101.0), {"xmin": 1e6}, "xmin"),  # empty tail
        (np.arange(1.0, 101.0), {"xmin": 95.0}, "min_tail"),  # tail of 6 < 10
        (np.arange(1.0, 101.0), {"xmin": 10.0, "xmax": 5.0}, "xmax"),
        ([1.0, 2.0, np.nan] * 10, {}, "NaN"),
        ([1.0, 2.0, np.inf] * 10, {}, "infinite"),
        ([1.0, 2.0, -3.0] * 10, {}, "negative"),
        ([1.5, 2.0, 3.0] * 10, {"discrete": True}, "non-integer"),
    ],
)
def test_fit_refuses_instead_of_guessing(x, kw, needle):
    with pytest.raises(FitError, match=needle) as e:
        aekit.fit_power_law(np.asarray(x, float), **kw)
    assert "\n" not in str(e.value)


def test_cli_fit_on_degenerate_column_exit_2(tmp_path, capsys):
    p = tmp_path / "t.csv"
    pd.DataFrame({"a": [3.0] * 40, "b": [np.nan] * 40}).to_csv(p, index=False)
    for col in ("a", "b", "missing"):
        code = main(["fit", str(p), "--column", col, "--xmin", "1"])
        err = capsys.readouterr().err
        assert code == 2 and len(err.strip().splitlines()) == 1, (col, err)


# ----------------------------------------------------------------------------- saturation
def test_clipped_channel_is_flagged_not_rejected(tmp_path):
    st = fu.stream(4)
    # a burst twice the channel's range (no full scale known: the plateau heuristic decides;
    # it needs >= 256 distinct levels in the hit, so a very short clipped hit stays unflagged)
    st[2].data = fu.burst_counts(onset=fu.ONSET + 14, seed=2, amp=20000.0, clip=8000.0)
    p = tmp_path / "clip.mseed"
    st.write(str(p), format="MSEED")
    hits = aekit.detect_hits(aekit.read(p)).set_index("channel")
    assert sorted(hits.index) == [1, 2, 3, 4]  # the clipped hit is kept
    assert bool(hits.loc[3, "clipped"]) and not hits.drop(3)["clipped"].any()
    assert hits.loc[3, "amplitude_v"] == pytest.approx(8000.0)
    # its onset is as good as the unclipped channels' (the burst start is not saturated)
    assert abs(hits.loc[3, "onset_sample"] - (fu.ONSET + 14)) < 3


def test_clipped_tradb_records_against_full_scale():
    st = aekit.read(fu.DATA / "sample.tradb")
    free = aekit.detect_hits(st)
    assert not free["clipped"].any()  # the example's bursts stay below int16 full scale
    # a full scale below the peaks (as if the recorder had a 10 mV range) flags every hit
    low = aekit.detect_hits(st, clip_v=0.01)
    assert len(low) == len(free) and low["clipped"].all()
    np.testing.assert_allclose(low["amplitude_v"], free["amplitude_v"])


def test_general_tau_full_form_memory_is_bounded():
    # tau != 1 with gradual creation: the state sum ran over all ~5e4 grid nodes x 512 terms
    # at once (1.6 GB here; 24 GB and an OOM kill at the 2e6-node grid cap, found by fuzzing)
    import tracemalloc

    p = cdm.Params(alpha=1.0, a=1.5, q=1.5 / 0.9, K=1000, beta=0.02,
                   disorder=cdm.Weibull(2.0), eps_d=0.02)
    tracemalloc.start()
    try:
        s = cdm.sigma(p, [0.02, 0.05], form="full")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 400 * 2**20, peak / 2**20
    assert np.all(np.isfinite(s)) and s[1] > s[0] > 0
    # a = 1 (no stiffening): E[a^k] = 1 exactly, without summing the states
    flat = p.replace(a=1.0, q=1.0 / 0.9)
    np.testing.assert_array_equal(cdm.hardening(flat, [0.01, 0.1, 1.0]), 1.0)
