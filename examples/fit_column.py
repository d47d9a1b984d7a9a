"""Fit a power law to a column of any table (Parquet or CSV) and plot its distribution.

    python examples/fit_column.py TABLE COLUMN [--discrete] [--png out.png] [--bootstrap N]

For example the peak amplitudes of events (``events.parquet amplitude_v``) or the avalanche
sizes of a model catalog (``catalog.parquet s --discrete``). Prints the exponent with its
interval, the range, the goodness-of-fit p-value, the comparison with delta = 1.15 +- 0.05
and the model comparison; writes the log-binned density and CCDF with the fitted law.
Same numbers as ``aekit fit TABLE --column COLUMN``.
"""

from __future__ import annotations

import argparse

import aekit
from aekit.report import analysis, figures


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("table", help="Parquet or CSV table")
    ap.add_argument("column", help="column to fit (positive values)")
    ap.add_argument("--discrete", action="store_true", help="integer-valued data")
    ap.add_argument("--unit", default="", help="unit of the column, for the plot")
    ap.add_argument("--bootstrap", type=int, default=200, help="goodness-of-fit replicates")
    ap.add_argument("--png", default=None, help="write the distribution figure here")
    args = ap.parse_args()

    df = aekit.read_table(args.table, columns=[args.column])
    res = analysis.fit_column(df, args.column, table=args.table, unit=args.unit,
                              discrete=args.discrete, xmin="auto", xmax="auto",
                              bootstrap=args.bootstrap, seed=0)
    if res.fit is None:
        raise SystemExit(f"no fit: {res.error}")
    print(res.fit.summary())  # includes the comparison with delta = 1.15 +- 0.05
    if res.comparison is not None:
        print(f"model comparison: {res.comparison.preferred} — {res.comparison.reason}")
    if args.png:
        fig = figures.distribution_figure(res.values, res.fit, quantity=args.column,
                                          unit=args.unit or "1", discrete=args.discrete)
        print(f"figure: {figures.save_png(fig, args.png)}")


if __name__ == "__main__":
    main()
