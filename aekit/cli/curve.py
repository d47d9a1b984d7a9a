"""``aekit curve``: the model's analytic force-strain curve."""

from __future__ import annotations

from aekit.cli._common import FMT, not_available, positive_float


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
    p.add_argument("-o", "--output", required=True, help="curve table (.csv or .parquet)")
    return p


def run(args) -> int:
    not_available("curve", 3)
    return 2
