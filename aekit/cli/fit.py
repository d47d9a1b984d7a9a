"""``aekit fit``: maximum-likelihood power-law exponent of any table column."""

from __future__ import annotations

import argparse

from aekit.cli._common import FMT, positive_int


def _bound(text: str) -> str | float | None:
    t = text.strip().lower()
    if t in ("auto",):
        return "auto"
    if t in ("none", "inf"):
        return None
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a number, 'auto' or 'none', got {text!r}"
        ) from None


def register(sub):
    p = sub.add_parser(
        "fit",
        help="fit a power-law exponent to a column of a table",
        description=(
            "Maximum-likelihood power-law fit (continuous or discrete, truncated or not) with "
            "Fisher error, exact or profile-likelihood interval, KS-scan or widest-range "
            "selection, optional bootstrap goodness of fit and a comparison with a reference."
        ),
        formatter_class=FMT,
    )
    p.add_argument("table", help="table file (.parquet or .csv)")
    p.add_argument("--column", required=True, help="column to fit")
    p.add_argument("--discrete", action="store_true", help="integer-valued data (e.g. sizes s)")
    p.add_argument("--xmin", type=_bound, default="auto",
                   help="lower bound: a number, 'auto' (KS scan) or 'none' (smallest value)")
    p.add_argument("--xmax", type=_bound, default=None,
                   help="upper bound: a number, 'auto' (widest-range search) or 'none'")
    p.add_argument("--reference", type=float, default=None,
                   help="reference exponent to compare with (the paper: 1.15)")
    p.add_argument("--reference-err", type=float, default=None,
                   help="uncertainty of the reference exponent (the paper: 0.05)")
    p.add_argument("--bootstrap", type=int, default=0,
                   help="replicates of the goodness-of-fit bootstrap (0: none)")
    p.add_argument("--n-sims", type=positive_int, default=100,
                   help="Monte Carlo replicates per range of --xmax auto")
    p.add_argument("--seed", type=int, default=None, help="random seed of bootstrap/Monte Carlo")
    p.add_argument("--min-tail", type=int, default=10, help="fewest values in the fitted range")
    p.add_argument("--ci-level", type=float, default=0.68, help="confidence level of the interval")
    p.add_argument("--drop-invalid", action="store_true",
                   help="drop NaN, inf and non-positive values (count reported) instead of failing")
    p.add_argument("--compare", action="store_true",
                   help="also fit the alternatives (exponential, lognormal, ...) and say which "
                        "model the data need")
    p.add_argument("--json", default=None, help="write the result as JSON to this file")
    return p


def run(args) -> int:
    import warnings

    from aekit.errors import ParameterError
    from aekit.fit import FitWarning, compare_alternatives, fit_power_law
    from aekit.tables import read_table, write_json

    if args.bootstrap < 0:
        raise ParameterError(f"--bootstrap: must be >= 0, got {args.bootstrap}")
    df = read_table(args.table, columns=[args.column])  # input errors first, naming the file
    col = df[args.column]
    try:
        x = col.to_numpy(dtype=float, na_value=float("nan"))
    except (TypeError, ValueError):
        raise ParameterError(
            f"{args.table}: column {args.column} is not numeric ({col.dtype})"
        ) from None
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always", FitWarning)  # the notes are printed below instead
        fit = fit_power_law(
            x, discrete=args.discrete, xmin=args.xmin, xmax=args.xmax, min_tail=args.min_tail,
            ci_level=args.ci_level, bootstrap=args.bootstrap, seed=args.seed,
            reference=args.reference, reference_err=args.reference_err,
            drop_invalid=args.drop_invalid, n_sims=args.n_sims,
            name=f"{args.table}: column {args.column}",
        )
    print(fit.summary())
    for note in fit.notes:
        print(f"note: {note}")
    out = {"table": str(args.table), "column": args.column, **fit.to_dict()}
    if args.compare:
        cmp = compare_alternatives(x, fit)
        print(cmp.reason)
        out["alternatives"] = cmp.to_dict()
    if args.json:
        write_json(out, args.json)
    return 0
