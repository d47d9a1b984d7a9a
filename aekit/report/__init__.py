"""Reports of a processed run: one self-contained HTML file, report.json and PNG figures.

>>> import aekit
>>> aekit.write_report("out", "out/report.html")          # doctest: +SKIP

Modules: :mod:`~aekit.report.run` (load the tables, find the truth), :mod:`~aekit.report.analysis`
(fits, recovered vs true), :mod:`~aekit.report.figures` (matplotlib, Agg),
:mod:`~aekit.report.waveforms` (example records re-picked), :mod:`~aekit.report.html`
(the page), :mod:`~aekit.report.core` (``write_report``).
"""

from __future__ import annotations

from aekit.report.core import build_report, write_report
from aekit.report.run import Run, find_truth, load_run

__all__ = ["Run", "build_report", "find_truth", "load_run", "write_report"]
