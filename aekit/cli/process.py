"""``aekit process``: recorder files in, hits / events / activity tables out."""

from __future__ import annotations

from aekit.cli._common import FMT, not_available, positive_float, positive_int


def register(sub):
    p = sub.add_parser(
        "process",
        help="read recorder files, pick onsets, measure hits, build events and activity",
        description="Writes OUTDIR/hits.parquet, events.parquet, activity.csv and failures.csv.",
        formatter_class=FMT,
    )
    p.add_argument("inputs", nargs="+", metavar="INPUT",
                   help="recorder files or directories (any ObsPy format, Vallen .tradb)")
    p.add_argument("-o", "--output", required=True, help="output directory")
    p.add_argument("--picker", default=None, help="onset picker (default: the benchmarked best)")
    p.add_argument("--threshold-db", type=float, default=None,
                   help="hit threshold in dB_AE (re 1 uV); default: the recorder's threshold")
    p.add_argument("--window", type=positive_float, default=30.0,
                   help="activity window length, s")
    p.add_argument("--load", default=None,
                   help="load curve CSV (time and displacement or strain, force)")
    p.add_argument("--workers", type=positive_int, default=1,
                   help="local worker processes (1 runs in-process)")
    p.add_argument("--scheduler", default=None, help="address of an existing dask scheduler")
    return p


def run(args) -> int:
    not_available("process", 4)
    return 2
