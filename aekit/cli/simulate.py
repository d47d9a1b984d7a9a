"""``aekit simulate``: run the force-chain model and write its event catalog."""

from __future__ import annotations

from aekit.cli._common import FMT, not_available, positive_float, positive_int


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
    p.add_argument("--eps-max", type=positive_float, default=0.1,
                   help="final strain of the loading (dimensionless)")
    p.add_argument("--seed", type=int, default=None, help="random seed (default: fresh entropy)")
    p.add_argument("--method", choices=("records", "matrix", "stepped"), default=None,
                   help="Monte Carlo engine (default: records when a = q, else matrix)")
    p.add_argument("-o", "--output", required=True,
                   help="catalog file (.parquet, or .csv)")
    return p


def run(args) -> int:
    not_available("simulate", 3)
    return 2
