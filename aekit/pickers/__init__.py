"""Onset pickers: NumPy records in, sub-sample onsets (or NaN) and a quality in [0, 1] out.

``aekit.pick(data, fs, method=None, **options) -> Pick(onset, quality)``. ``data`` is one record
(1-D: float onset and quality) or records x samples (2-D: one onset and quality per row); onsets
are in samples from the first sample of the record, NaN when no reliable onset was found (never a
silent edge pick). All pickers are vectorised across records; only the STA/LTA pickers loop over
records because ObsPy's C routines take one trace per call.

Names (:data:`PICKERS`): threshold, stalta, recursive_stalta, aic, hinkley, energy_ratio,
modified_energy_ratio, two_step. :data:`DEFAULT_PICKER` was chosen from benchmarks/bench_pickers.py
(docs/pickers.md).
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from aekit.errors import ParameterError
from aekit.pickers._common import as_records
from aekit.pickers.aic import aic_pick
from aekit.pickers.energy import energy_ratio_pick, modified_energy_ratio_pick
from aekit.pickers.hinkley import hinkley_pick
from aekit.pickers.stalta import recursive_stalta_pick, stalta_pick
from aekit.pickers.synthetic import burst_shape, synthetic_burst
from aekit.pickers.threshold import threshold_pick
from aekit.pickers.two_step import two_step_pick

__all__ = ["DEFAULT_PICKER", "PICKERS", "Pick", "burst_shape", "pick", "synthetic_burst"]


class Pick(NamedTuple):
    """Result of :func:`pick`: onset (samples; NaN = none) and quality in [0, 1]."""

    onset: Any
    quality: Any


PICKERS: dict[str, Callable[..., tuple[np.ndarray, np.ndarray]]] = {
    "threshold": threshold_pick,
    "stalta": stalta_pick,
    "recursive_stalta": recursive_stalta_pick,
    "aic": aic_pick,
    "hinkley": hinkley_pick,
    "energy_ratio": energy_ratio_pick,
    "modified_energy_ratio": modified_energy_ratio_pick,
    "two_step": two_step_pick,
}

DEFAULT_PICKER = "two_step"


@functools.lru_cache(maxsize=64)
def _options_of(fn: Callable[..., Any]) -> list[str]:
    """Option names of a picker function (inspect.signature costs ~50 us: once per function)."""
    return [p for p in inspect.signature(fn).parameters if p not in ("x", "fs")]


def pick(data: Any, fs: float, method: str | None = None, **options: Any) -> Pick:
    """Pick burst onsets.

    Parameters
    ----------
    data : array_like
        One record (1-D) or records x samples (2-D), any units (V).
    fs : float
        Sampling rate, Hz (window options of the pickers are in seconds).
    method : str, optional
        A name of :data:`PICKERS`; default :data:`DEFAULT_PICKER`.
    **options
        Options of that picker (see its function, e.g. ``aekit.pickers.two_step.two_step_pick``).

    Returns
    -------
    Pick
        ``onset``: float samples from the first sample (NaN when no reliable onset);
        ``quality``: float in [0, 1]. Scalars for 1-D input, arrays of one value per row for 2-D.

    Raises
    ------
    ParameterError
        Unknown method or option, bad option value, bad ``fs`` or data shape.
    """
    name = DEFAULT_PICKER if method is None else str(method)
    try:
        fn = PICKERS[name]
    except KeyError:
        raise ParameterError(
            f"method: unknown picker {name!r} (choose from {', '.join(PICKERS)})"
        ) from None
    allowed = _options_of(fn)
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise ParameterError(
            f"{name}: unknown option(s) {', '.join(unknown)} (has {', '.join(allowed)})"
        )
    x, one = as_records(data, fs)
    if x.shape[0] == 0:  # no records: nothing to pick
        return Pick(np.zeros(0), np.zeros(0))
    # NaN/inf rows are flagged by each picker; their arithmetic warnings are noise
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        onset, quality = fn(x, float(fs), **options)
    onset = np.asarray(onset, dtype=np.float64)
    quality = np.asarray(quality, dtype=np.float64)
    if one:
        return Pick(float(onset[0]), float(quality[0]))
    return Pick(onset, quality)
