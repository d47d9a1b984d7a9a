"""``aekit report``: one self-contained HTML report of a processed run."""

from __future__ import annotations

from aekit.cli._common import FMT


def register(sub):
    p = sub.add_parser(
        "report",
        help="write an HTML report (plus JSON and PNG figures) of a processed run",
        description="Reads the tables in OUTDIR written by 'aekit process' (and the truth of "
        "'aekit synth' when found next to the inputs) and writes one self-contained HTML file, "
        "with <stem>.json and <stem>_<figure>.png next to it.",
        formatter_class=FMT,
    )
    p.add_argument("outdir", help="directory written by 'aekit process'")
    p.add_argument("-o", "--output", required=True, help="report HTML file")
    p.add_argument("--truth", default=None,
                   help="truth.parquet of a synthetic run (default: found next to the inputs)")
    p.add_argument("--no-truth", action="store_true", help="ignore any truth table")
    p.add_argument("--load", default=None,
                   help="load curve CSV (default: the one given to 'aekit process')")
    p.add_argument("--waveforms", type=int, default=4, help="number of example waveforms")
    p.add_argument("--bootstrap", type=int, default=200,
                   help="bootstrap replicates of the goodness-of-fit p-values (0: none)")
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap")
    p.add_argument("--picker", default=None, help="picker of the example waveforms")
    return p


def run(args) -> int:
    from aekit.errors import ParameterError
    from aekit.report import write_report

    if args.waveforms < 0:
        raise ParameterError(f"--waveforms: must be >= 0, got {args.waveforms}")
    if args.bootstrap < 0:
        raise ParameterError(f"--bootstrap: must be >= 0, got {args.bootstrap}")
    truth = False if args.no_truth else args.truth
    path = write_report(args.outdir, args.output, truth=truth, load=args.load,
                        n_waveforms=args.waveforms, bootstrap=args.bootstrap, seed=args.seed,
                        picker=args.picker)
    print(f"report: {path}")
    return 0
