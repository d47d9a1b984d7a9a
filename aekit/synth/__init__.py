"""Synthetic recorder files with ground truth: a model catalog becomes 8-channel recordings.

``synthesize(catalog, out_dir, ...)`` writes Vallen ``.tradb`` (or MiniSEED where it
round-trips) plus ``truth.parquet`` and ``sensors.csv``; see :mod:`aekit.synth.synthesize`
for the conventions (volt scale, SNR, threshold, timing, seeds) and docs/synth.md.
"""

from __future__ import annotations

from aekit.synth.compare import join_hits
from aekit.synth.geometry import default_sensors, read_sensors, sensor_table
from aekit.synth.synthesize import CATALOG_REQUIRED, TRUTH_COLUMNS, synthesize

__all__ = [
    "CATALOG_REQUIRED",
    "TRUTH_COLUMNS",
    "default_sensors",
    "join_hits",
    "read_sensors",
    "sensor_table",
    "synthesize",
]
