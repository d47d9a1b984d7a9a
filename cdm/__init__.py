"""cdm — the inverted continuous-damage fiber-bundle model of force chains.

Physics only: parameters, threshold distributions, exact Monte Carlo engines and analytic
laws. No file I/O and no plotting live here.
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
