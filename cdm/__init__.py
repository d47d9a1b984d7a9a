"""cdm — the inverted continuous-damage fiber-bundle model of force chains.

Physics only: parameters, threshold distributions, exact Monte Carlo engines and analytic
laws. No file I/O and no plotting live here.
"""

from __future__ import annotations

from cdm.errors import AekitError, NumericalError, ParameterError

__all__ = ["AekitError", "NumericalError", "ParameterError"]
