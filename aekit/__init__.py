"""aekit — acoustic-emission avalanche statistics.

Recorder files (through ObsPy and vendor plugins) -> onsets -> hits -> events -> activity ->
maximum-likelihood power-law exponents -> reports; plus synthetic recorder files made from
the :mod:`cdm` model with known ground truth.

The public functions are imported lazily so that ``import aekit`` stays fast and a missing
optional piece does not break the rest.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

# public name -> module that defines it
_EXPORTS = {
    "read": "aekit.io.read",
    "pick": "aekit.pickers",
    "detect_hits": "aekit.hits",
    "hit_features": "aekit.features",
    "build_events": "aekit.events",
    "activity": "aekit.windows",
    "fit_power_law": "aekit.fit",
    "PowerLawFit": "aekit.fit",
    "synthesize": "aekit.synth",
    "process": "aekit.batch",
    "write_report": "aekit.report",
    "read_table": "aekit.tables",
    "write_table": "aekit.tables",
}

__all__ = ["__version__", *sorted(_EXPORTS)]


def __getattr__(name: str) -> Any:
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'aekit' has no attribute {name!r}") from None
    return getattr(importlib.import_module(module), name)


def __dir__() -> list[str]:
    return __all__
