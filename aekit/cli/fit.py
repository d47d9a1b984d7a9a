"""``aekit fit``: maximum-likelihood power-law exponent of any table column."""

from __future__ import annotations

from aekit.cli._common import FMT, not_available


def register(sub):
    p = sub.add_parser(
        "fit",
        help="fit a power-law exponent to a column of a table",
        description="Maximum-likelihood power-law fit (continuous or discrete, truncated or not).",
        formatter_class=FMT,
    )
    p.add_argument("table", help="table file (.parquet or .csv)")
    p.add_argument("--column", required=True, help="column to fit")
    p.add_argument("--discrete", action="store_true", help="integer-valued data (e.g. sizes s)")
    p.add_argument("--xmin", default="auto", help="lower bound, a number or 'auto' (KS scan)")
    p.add_argument("--xmax", default=None,
                   help="upper bound, a number, 'auto' (widest-range search) or none")
    p.add_argument("--reference", type=float, default=None,
                   help="reference exponent to compare with (the paper: 1.15)")
    p.add_argument("--reference-err", type=float, default=None,
                   help="uncertainty of the reference exponent (the paper: 0.05)")
    p.add_argument("--json", default=None, help="write the result as JSON to this file")
    return p


def run(args) -> int:
    from aekit.tables import read_table

    read_table(args.table, columns=[args.column])  # input errors first, naming the file
    not_available("fit", 6)
    return 2
