"""Maximum-likelihood power-law fitting that stays right where common tools fail.

Public API::

    fit_power_law(x, *, discrete=False, xmin=None, xmax=None, ...) -> PowerLawFit
    compare_alternatives(x, fit) -> Comparison
    b_value(db, *, threshold_db, bin_width=1.0, convention="floor") -> BValueFit

See ``docs/fitting.md`` for the theory, the tests and the measured accuracy and speed.
"""

from __future__ import annotations

from aekit.fit.alternatives import Comparison, compare_alternatives
from aekit.fit.api import FitWarning, fit_power_law
from aekit.fit.binned import BValueFit, b_value
from aekit.fit.result import PowerLawFit

__all__ = [
    "BValueFit",
    "Comparison",
    "FitWarning",
    "PowerLawFit",
    "b_value",
    "compare_alternatives",
    "fit_power_law",
]
