"""Issue 10, property-based: arbitrary samples and data only ever give AekitError or sane output.

detect_hits on any float trace (zeros, constants, spikes, 1e300, denormals, NaN-free by the
reader's contract), fit_power_law on any float array (NaN, inf, negatives included), and the
analytic law on any valid parameter set with tau = 1.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from obspy import Stream, Trace
from obspy.core import AttribDict

import aekit
import cdm
from aekit.errors import AekitError, FitError

SETTINGS = settings(max_examples=120, deadline=None,
                    suppress_health_check=list(HealthCheck))
finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


def _stream(x: np.ndarray, layout: str) -> Stream:
    tr = Trace(np.asarray(x, dtype=np.float64))
    tr.stats.sampling_rate = 1e6
    tr.stats.aekit = AttribDict(file="h.mseed", channel=1,
                                record=1 if layout == "triggered" else -1, layout=layout,
                                pretrigger=64 if layout == "triggered" else 0,
                                threshold_v=float("nan"), start_ns=0, t0_ns=0)
    return Stream([tr])


@SETTINGS
@given(
    base=st.lists(finite, min_size=1, max_size=40),
    n=st.integers(1, 3000),
    scale=st.sampled_from([0.0, 1e-310, 1e-6, 1.0, 1e6, 1e300]),
    layout=st.sampled_from(["continuous", "triggered"]),
    picker=st.sampled_from([None, "threshold", "aic", "energy_ratio", "stalta"]),
)
def test_detect_hits_any_trace(base, n, scale, layout, picker):
    with np.errstate(over="ignore", invalid="ignore"):
        x = np.resize(np.asarray(base) * scale, n)
    x = np.where(np.isfinite(x), x, 0.0)  # the reader refuses NaN/inf before this point
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            h = aekit.detect_hits(_stream(x, layout), picker=picker)
    except AekitError:
        return
    assert list(h.columns[:3]) == ["file", "channel", "record"]
    if len(h):
        assert (h["amplitude_v"] >= 0).all() and (h["duration_s"] >= 0).all()
        assert (h["onset_sample"].dropna() >= 0).all()
        assert (h["onset_sample"].dropna() < n).all()


@SETTINGS
@given(
    x=st.lists(st.floats(width=64), min_size=0, max_size=60),
    discrete=st.booleans(),
    xmin=st.one_of(st.none(), st.floats(1e-300, 1e300)),
    xmax=st.one_of(st.none(), st.floats(1e-300, 1e300)),
)
def test_fit_any_data(x, discrete, xmin, xmax):
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            f = aekit.fit_power_law(np.asarray(x, float), discrete=discrete, xmin=xmin,
                                    xmax=xmax)
    except FitError:
        return
    except AekitError:
        return
    assert math.isfinite(f.alpha) and math.isfinite(f.sigma) and f.sigma >= 0
    assert f.n_tail >= 1


@SETTINGS
@given(
    alpha=st.floats(0.2, 3.0), a=st.floats(1.0, 2.0),
    K=st.one_of(st.integers(1, 10**6), st.just(math.inf)),
    m=st.floats(0.3, 5.0),
    eps=st.lists(st.floats(0.0, 1.0), min_size=1, max_size=5),
    form=st.sampled_from(["fixed", "infinite"]),
)
def test_analytic_law_any_parameters(alpha, a, K, m, eps, form):
    p = cdm.Params(alpha=alpha, a=a, q=a, K=K, beta=0.0, disorder=cdm.Weibull(m), eps_d=0.02)
    try:
        s = np.asarray(cdm.sigma(p, eps, form=form))
    except AekitError:  # NumericalError: a^K beyond float64
        assert math.isfinite(K) and K * math.log(a) > 700
        return
    assert not np.isnan(s).any() and (s >= 0).all()
    if form == "fixed" and math.isfinite(K):
        assert np.isfinite(s).all()  # finite K: bounded by a^K x^alpha, never inf
