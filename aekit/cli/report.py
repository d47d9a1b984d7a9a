"""``aekit report``: one self-contained HTML report of a processed run."""

from __future__ import annotations

from aekit.cli._common import FMT, not_available


def register(sub):
    p = sub.add_parser(
        "report",
        help="write an HTML report (plus JSON and PNG figures) of a processed run",
        description="Reads the tables in OUTDIR written by 'aekit process' (and 'aekit synth').",
        formatter_class=FMT,
    )
    p.add_argument("outdir", help="directory written by 'aekit process'")
    p.add_argument("-o", "--output", required=True, help="report HTML file")
    return p


def run(args) -> int:
    not_available("report", 7)
    return 2
