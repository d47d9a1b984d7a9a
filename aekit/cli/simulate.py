"""``aekit simulate``: run the force-chain model and write its event catalog."""

from __future__ import annotations

import math
import time

from aekit.cli._common import FMT, positive_float, positive_int


def register(sub):
    p = sub.add_parser(
        "simulate",
        help="simulate the force-chain damage model and write an event catalog",
        description="Monte Carlo simulation of the inverted continuous-damage model; writes one "
        "row per avalanche with parameters and seed in the table metadata.",
        formatter_class=FMT,
    )
    p.add_argument("--preset", default="paper", help="parameter preset: paper or literal")
    p.add_argument("--N0", type=positive_int, default=None,
                   help="saturation number of force lines (default: the preset's, 784)")
    p.add_argument("--K", default=None,
                   help="maximum restructurings per line, an integer or 'inf' (default: preset)")
    p.add_argument("--beta", type=float, default=None,
                   help="creation strain scale; 0 = all lines from the start (default: preset)")
    p.add_argument("--eps-max", type=positive_float, default=0.1,
                   help="final strain of the loading (dimensionless)")
    p.add_argument("--seed", type=int, default=None, help="random seed (default: fresh entropy)")
    p.add_argument("--method", choices=("records", "matrix", "stepped"), default=None,
                   help="Monte Carlo engine (default: records when a = q, else matrix)")
    p.add_argument("--d-eps", type=positive_float, default=None,
                   help="strain step of --method stepped (default 1e-4)")
    p.add_argument("--births", choices=("stratified", "random"), default="stratified",
                   help="birth strains of the lines: stratified quantiles or i.i.d. Exp(beta)")
    p.add_argument("--height", type=positive_float, default=0.1,
                   help="sample height in m (time = strain * height / speed)")
    p.add_argument("--gamma", type=float, default=1.0,
                   help="source amplitude exponent, amp_src = s**gamma")
    p.add_argument("-o", "--output", required=True,
                   help="catalog file (.parquet, or .csv)")
    from aekit.batch_cli import add_sweep_arguments

    add_sweep_arguments(p)  # --sweep, --replicates, --sweep-table, --workers, ... (issue 8)
    return p


def _params(args):
    """Preset plus the command-line overrides (ParameterError names a bad one)."""
    import cdm

    changes = {}
    if args.N0 is not None:
        changes["N0"] = args.N0
    if args.K is not None:
        text = str(args.K).strip().lower()
        if text in ("inf", "infinity"):
            changes["K"] = math.inf
        else:
            try:
                changes["K"] = int(text)
            except ValueError:
                raise cdm.ParameterError(
                    f"--K: expected an integer or 'inf', got {args.K!r}") from None
    if getattr(args, "beta", None) is not None:
        changes["beta"] = args.beta
    return cdm.Params.preset(args.preset, **changes)


def run(args) -> int:
    import cdm
    from aekit.batch_cli import wants_sweep
    from aekit.tables import write_table

    if wants_sweep(args):  # many runs as tasks: aekit.sweep (issue 8)
        from aekit.sweep import cli_run

        return cli_run(args)

    params = _params(args)
    t0 = time.perf_counter()
    df = cdm.simulate(params, args.eps_max, seed=args.seed, method=args.method,
                      d_eps=args.d_eps, births=args.births, height_m=args.height,
                      gamma=args.gamma)
    elapsed = time.perf_counter() - t0
    meta = df.attrs["metadata"]
    path = write_table(df, args.output, metadata=meta)
    n_lines = int(df["line_id"].nunique()) if len(df) else 0
    print(f"aekit simulate: {len(df)} events on {n_lines} of {params.N0} lines, "
          f"method {meta['method']}, seed {meta['seed']}, {elapsed:.2f} s -> {path}")
    return 0
