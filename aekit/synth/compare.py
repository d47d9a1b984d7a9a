"""Hits of a synthetic recording next to their truth: one row per (file, record) pair."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from aekit.errors import InputError

__all__ = ["join_hits"]


def join_hits(hits: pd.DataFrame, truth: pd.DataFrame) -> pd.DataFrame:
    """Join the hits of triggered synthetic records with the truth of their records.

    Parameters
    ----------
    hits : DataFrame
        Hits table (contract columns file, record, onset_ns, onset_sample, amplitude_v, ...),
        e.g. ``aekit.read_table("out/hits.parquet")``.
    truth : DataFrame
        The truth returned by :func:`~aekit.synth.synthesize` or read from truth.parquet.

    Returns
    -------
    DataFrame
        The hit columns, the truth columns of the record suffixed ``_t`` where names clash,
        and ``onset_error_samples`` (picked minus true arrival, samples), ``onset_error_ns``
        (onset_ns - arrival_ns) and ``amplitude_error_v`` (amplitude_v - peak_sampled_v).
        Files are matched by name, so the recording may have been moved.

    Raises
    ------
    InputError
        A column is missing, or a hit has no record in the truth (not a synthetic recording).
    """
    for name, df, cols in (("hits", hits, ("file", "record", "onset_ns", "onset_sample",
                                          "amplitude_v")),
                           ("truth", truth, ("file", "record", "arrival_ns", "arrival_sample",
                                             "peak_sampled_v", "recorded"))):
        missing = [c for c in cols if c not in df.columns]
        if missing:
            raise InputError(f"{name}: missing column(s) {', '.join(missing)}")
    h = hits.assign(_fname=[Path(str(f)).name for f in hits["file"]])
    t = truth[truth["recorded"].to_numpy(bool)]
    j = h.merge(t, left_on=["_fname", "record"], right_on=["file", "record"],
                suffixes=("", "_t"), how="left", indicator=True)
    lost = j["_merge"] != "both"
    if lost.any():
        row = j[lost].iloc[0]
        raise InputError(
            f"hits: {int(lost.sum())} hit(s) have no record in the truth, e.g. file "
            f"{row['file']} record {row['record']}"
        )
    j = j.drop(columns=["_fname", "_merge"])
    j["onset_error_samples"] = j["onset_sample"] - j["arrival_sample"]
    j["onset_error_ns"] = j["onset_ns"].to_numpy(np.int64) - j["arrival_ns"].to_numpy(np.int64)
    j["amplitude_error_v"] = j["amplitude_v"] - j["peak_sampled_v"]
    return j
