"""``aekit process``: recorder files in, hits / events / activity tables out."""

from __future__ import annotations

import importlib
import os
import sys

from aekit.cli._common import FMT, positive_float, positive_int
from aekit.errors import ParameterError

# Plug-in hooks "module:function": a per-file task (signature of aekit.batch.detect_file) and a
# post step (hits, window, load) -> (events, activity). The tests run the CLI on the stand-in
# chain through them; users can plug in their own reader/picker chain the same way.
TASK_ENV = "AEKIT_PROCESS_TASK"
POST_ENV = "AEKIT_PROCESS_POST"


def register(sub):
    p = sub.add_parser(
        "process",
        help="read recorder files, pick onsets, measure hits, build events and activity",
        description="Writes OUTDIR/hits.parquet, events.parquet, activity.csv, failures.csv and "
        "summary.json (per-file parts under OUTDIR/parts/; a rerun resumes). Exit code 3 when "
        "some inputs failed (listed in failures.csv).",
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
                   help="local dask worker processes (1 runs in-process, without dask)")
    p.add_argument("--scheduler", default=None,
                   help="address of an existing dask scheduler (default: $DASK_SCHEDULER_ADDRESS)")
    p.add_argument("--scheduler-file", default=None,
                   help="scheduler file of an existing dask cluster")
    p.add_argument("--retries", type=int, default=1,
                   help="extra attempts for an input that fails")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def _hook(env: str):
    spec = os.environ.get(env)
    if not spec:
        return None
    mod, _, name = spec.partition(":")
    try:
        return getattr(importlib.import_module(mod), name)
    except (ImportError, AttributeError, ValueError) as exc:
        raise ParameterError(f"{env}={spec}: cannot import it ({exc})") from exc


def run(args) -> int:
    from aekit.batch import process

    if args.scheduler and args.workers > 1:
        raise ParameterError("--workers and --scheduler: give one of them, not both")
    summary = process(
        args.inputs,
        args.output,
        picker=args.picker,
        threshold_db=args.threshold_db,
        window=args.window,
        load=args.load,
        workers=args.workers,
        scheduler=args.scheduler,
        scheduler_file=args.scheduler_file,
        progress=False if args.no_progress else None,
        retries=args.retries,
        task=_hook(TASK_ENV),
        post=_hook(POST_ENV),
    )
    print(f"aekit process: {summary.line()} -> {args.output}")
    types = set(summary.failures["error_type"])
    if summary.n_files and summary.n_failed == summary.n_files and types == {"ParameterError"}:
        # every input refused the same settings (unknown picker, threshold above full scale):
        # a usage error, exit 2, not a batch with bad inputs
        raise ParameterError(
            f"{summary.failures['message'].iloc[0]} (all {summary.n_files} input(s) failed; "
            f"see {summary.outputs['failures']})"
        )
    if summary.n_failed:
        print(f"aekit process: {summary.n_failed} input(s) failed, see "
              f"{summary.outputs['failures']}", file=sys.stderr)
    return summary.exit_code
