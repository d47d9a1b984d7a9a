"""``aekit synth``: a model catalog becomes synthetic recorder files with ground truth."""

from __future__ import annotations

from aekit.cli._common import FMT, not_available, positive_float


def register(sub):
    p = sub.add_parser(
        "synth",
        help="turn a model catalog into synthetic 8-channel recorder files",
        description="Write recorder files (Vallen .tradb by default) and truth.parquet from a "
        "catalog written by 'aekit simulate'.",
        formatter_class=FMT,
    )
    p.add_argument("catalog", help="catalog table written by 'aekit simulate'")
    p.add_argument("-o", "--output", required=True, help="output directory")
    p.add_argument("--snr-db", type=float, default=20.0,
                   help="signal-to-noise ratio of the median event, dB (peak / noise rms)")
    p.add_argument("--fs", type=positive_float, default=10e6, help="sampling rate, Hz")
    p.add_argument("--format", choices=("tradb", "mseed"), default="tradb",
                   help="recorder file format")
    p.add_argument("--seed", type=int, default=None, help="random seed (default: fresh entropy)")
    return p


def run(args) -> int:
    not_available("synth", 5)
    return 2
