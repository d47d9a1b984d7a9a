"""``aekit curve``: the model's analytic force-strain curve."""

from __future__ import annotations

from aekit.cli._common import FMT, positive_float, positive_int


def register(sub):
    p = sub.add_parser(
        "curve",
        help="write the analytic constitutive curve F(eps) of the model",
        description="Evaluate the model's constitutive law (paper eq. 1, 2 or 3) on a strain grid.",
        formatter_class=FMT,
    )
    p.add_argument("--preset", default="paper", help="parameter preset: paper or literal")
    p.add_argument("--form", choices=("full", "fixed", "infinite"), default="full",
                   help="full: gradual creation of lines (eq. 1); fixed: N0 lines from the start "
                   "(eq. 2); infinite: K = infinity (eq. 3)")
    p.add_argument("--eps-max", type=positive_float, default=0.1,
                   help="largest strain of the grid (dimensionless)")
    p.add_argument("--points", type=positive_int, default=1001,
                   help="number of grid points, uniform from 0 to --eps-max")
    p.add_argument("--N0", type=positive_int, default=None,
                   help="saturation number of force lines (default: the preset's)")
    p.add_argument("--K", default=None,
                   help="maximum restructurings per line, an integer or 'inf' (default: preset)")
    p.add_argument("-o", "--output", required=True, help="curve table (.csv or .parquet)")
    return p


def run(args) -> int:
    import numpy as np
    import pandas as pd

    import cdm
    from aekit.cli.simulate import _params
    from aekit.tables import write_table

    args.beta = None
    params = _params(args)
    if args.points < 2:
        raise cdm.ParameterError(f"--points: need at least 2, got {args.points}")
    eps = np.linspace(0.0, args.eps_max, args.points)
    s = cdm.sigma(params, eps, form=args.form)
    df = pd.DataFrame({"eps": eps, "sigma_over_E0": s, "force_n": params.N0 * params.E0 * s})
    meta = {"params": params.to_dict(), "form": args.form, "eps_max": args.eps_max}
    path = write_table(df, args.output, metadata=meta)
    print(f"aekit curve: {args.points} points, form {args.form}, F({args.eps_max:g}) = "
          f"{df['force_n'].iloc[-1]:.6g} N -> {path}")
    return 0
