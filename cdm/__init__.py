"""cdm — the inverted continuous-damage fiber-bundle model of force chains.

Physics only: parameters, threshold distributions, exact Monte Carlo engines and analytic
laws. No file I/O and no plotting live here, and cdm never imports aekit.

- :class:`Params` (``Params.preset("paper" | "literal")``), :class:`Weibull`, :class:`Uniform`
- :func:`simulate` -> event catalog (engines "records", "matrix", "stepped"),
  :func:`stress_along_catalog`
- analytic laws: :func:`sigma` (sigma/E0, eqs. 1-3), :func:`force` (N), :func:`eps_c`,
  :func:`hardening` / :func:`log_hardening` (E[a^k]), :func:`harmonic`,
  :func:`size_distribution`, :func:`event_rate`, :func:`size_law_at`,
  :func:`state_probabilities` (any tau), :func:`divergence_prefactor`,
  :func:`divergence_asymptote`, :func:`threshold_density`
- :func:`fit_curve` -> :class:`CurveFit`, :func:`power_law_exponent`
"""

from __future__ import annotations

from cdm.analytic import (
    divergence_asymptote,
    divergence_prefactor,
    eps_c,
    event_rate,
    force,
    hardening,
    harmonic,
    log_hardening,
    log_harmonic,
    log_sigma,
    sigma,
    size_distribution,
    size_law_at,
    state_probabilities,
    threshold_density,
)
from cdm.disorder import Disorder, Uniform, Weibull
from cdm.errors import AekitError, NumericalError, ParameterError
from cdm.fit import CurveFit, fit_curve, power_law_exponent
from cdm.params import Params
from cdm.simulate import simulate
from cdm.stress import stress_along_catalog

__all__ = [
    "AekitError",
    "CurveFit",
    "Disorder",
    "NumericalError",
    "ParameterError",
    "Params",
    "Uniform",
    "Weibull",
    "divergence_asymptote",
    "divergence_prefactor",
    "eps_c",
    "event_rate",
    "fit_curve",
    "force",
    "hardening",
    "harmonic",
    "log_hardening",
    "log_harmonic",
    "log_sigma",
    "power_law_exponent",
    "sigma",
    "simulate",
    "size_distribution",
    "size_law_at",
    "state_probabilities",
    "stress_along_catalog",
    "threshold_density",
]
