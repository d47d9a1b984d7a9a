"""STA/LTA detectors (ObsPy's C implementations) used as pickers: first trigger-on crossing."""

from __future__ import annotations

import numpy as np

from aekit.errors import ParameterError
from aekit.pickers._common import bad_rows, first_crossing, log_quality, samples


def _run(
    x: np.ndarray, fs: float, kind: str, sta_s: float, lta_s: float, on: float
) -> tuple[np.ndarray, np.ndarray]:
    from obspy.signal.trigger import classic_sta_lta, recursive_sta_lta

    nsta = samples(sta_s, fs, "sta_s", minimum=2)
    nlta = samples(lta_s, fs, "lta_s", minimum=nsta + 1)
    if nlta <= nsta:
        raise ParameterError(f"lta_s: must be longer than sta_s ({lta_s} <= {sta_s})")
    if not (np.isfinite(on) and on > 1):
        raise ParameterError(f"on: expected a trigger level > 1, got {on!r}")
    n = x.shape[1]
    if nlta + 2 >= n:
        raise ParameterError(f"lta_s: {nlta} samples leave nothing to search in {n}-sample records")
    fn = classic_sta_lta if kind == "classic" else recursive_sta_lta
    # ObsPy's C routines take one 1-D array per call: a loop over records (not samples)
    cf = np.stack([fn(np.ascontiguousarray(row), nsta, nlta) for row in x])
    start = nlta if kind == "classic" else 3 * nlta
    if start + 2 >= n:
        raise ParameterError(f"lta_s: {nlta} samples leave nothing to search in {n}-sample records")
    onset = first_crossing(cf, on, start=start)
    onset[bad_rows(x)] = np.nan
    peak = cf[:, start:].max(axis=1)
    quality = np.where(np.isnan(onset), 0.0, log_quality(peak / on, 1.0, 10.0))
    return onset, quality


def stalta_pick(
    x: np.ndarray, fs: float, *, sta_s: float = 5e-6, lta_s: float = 50e-6, on: float = 3.0
) -> tuple[np.ndarray, np.ndarray]:
    """Classic STA/LTA (ObsPy ``classic_sta_lta``): onset at the first ``cf >= on``.

    Parameters
    ----------
    sta_s, lta_s : float
        Short and long window, s. Samples before the first full LTA window are not searched.
    on : float
        Trigger level of the ratio.

    Returns
    -------
    onset, quality : ndarray
        Sub-sample onset (NaN when the ratio never reaches ``on``), quality from the peak ratio
        (0 at ``on``, 1 at 10 ``on``). A detector: late by several samples at low SNR.
    """
    return _run(x, fs, "classic", sta_s, lta_s, on)


def recursive_stalta_pick(
    x: np.ndarray, fs: float, *, sta_s: float = 5e-6, lta_s: float = 25e-6, on: float = 2.0
) -> tuple[np.ndarray, np.ndarray]:
    """Recursive STA/LTA (ObsPy ``recursive_sta_lta``): onset at the first ``cf >= on``.

    Same outputs as :func:`stalta_pick`. The recursive averages start from zero, so the ratio
    is inflated for a few LTA lengths: the search starts after 3 LTA lengths (LTA at 95 %).
    """
    return _run(x, fs, "recursive", sta_s, lta_s, on)
