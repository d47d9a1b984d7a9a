"""Process a folder of recorder files and write a report.

    python examples/process_folder.py RECORDINGS/ -o OUTDIR [--load load.csv] [--picker NAME]

Any format aekit.read opens (Vallen .tradb, MiniSEED, SAC, SEG-2, WAV, ...), searched
recursively. Writes OUTDIR/hits.parquet, events.parquet, activity.csv, failures.csv,
summary.json and OUTDIR/report.html (+ report.json, report_*.png). Same as
``aekit process RECORDINGS/ -o OUTDIR && aekit report OUTDIR -o OUTDIR/report.html``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import aekit


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", help="folder of recorder files")
    ap.add_argument("-o", "--output", required=True, help="output directory")
    ap.add_argument("--load", default=None, help="load curve CSV (time, strain, force)")
    ap.add_argument("--picker", default=None, help="onset picker (default: the library's)")
    args = ap.parse_args()

    summary = aekit.process([args.folder], args.output, load=args.load, picker=args.picker)
    print(f"{summary.n_files} files: {summary.n_hits} hits, {summary.n_events} events, "
          f"{summary.n_failed} failed (see failures.csv)")
    html = aekit.write_report(args.output, Path(args.output) / "report.html", load=args.load)
    print(f"report: {html}")


if __name__ == "__main__":
    main()
