"""Command-line options of the sweeps of ``aekit simulate`` (import-light: argparse only).

Kept apart from :mod:`aekit.sweep` so that building the CLI parser does not import numpy or
pandas; the sweep itself runs in :func:`aekit.sweep.cli_run`.
"""

from __future__ import annotations

from typing import Any

from aekit.cli._common import positive_int

__all__ = ["MAX_RUNS", "add_sweep_arguments", "wants_sweep"]

#: a sweep larger than this needs ``yes=True`` (CLI ``--yes``)
MAX_RUNS = 10_000


def add_sweep_arguments(p: Any) -> None:
    """Add the sweep options to the ``aekit simulate`` parser."""
    g = p.add_argument_group(
        "sweeps (with --sweep or --sweep-table, -o is an output directory: runs/, summary.csv)")
    g.add_argument("--sweep", action="append", default=None, metavar="PARAM=v1,v2,...",
                   help="sweep a parameter of cdm.Params (or m, the Weibull modulus); repeat "
                   "for a grid (Cartesian product)")
    g.add_argument("--sweep-table", default=None, metavar="FILE",
                   help="CSV/Parquet table of parameter sets, one per row")
    g.add_argument("--replicates", type=positive_int, default=1,
                   help="runs per parameter set, each with its own child seed")
    g.add_argument("--workers", type=positive_int, default=1,
                   help="local dask worker processes (1 runs in-process, without dask)")
    g.add_argument("--scheduler", default=None,
                   help="address of an existing dask scheduler (default: $DASK_SCHEDULER_ADDRESS)")
    g.add_argument("--scheduler-file", default=None,
                   help="scheduler file of an existing dask cluster")
    g.add_argument("--yes", action="store_true",
                   help=f"run a sweep of more than {MAX_RUNS} runs")


def wants_sweep(args: Any) -> bool:
    """True when the ``aekit simulate`` arguments ask for a sweep."""
    return bool(getattr(args, "sweep", None) or getattr(args, "sweep_table", None))
