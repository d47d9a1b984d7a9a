"""Activity per 30 s window and the amplitude distribution of a processed run, as PNGs.

    python examples/activity_and_amplitudes.py OUTDIR [--prefix fig]

OUTDIR is a directory written by ``aekit process``. Writes ``<prefix>_activity.png`` (hits,
events and summed energy per window, cumulative energy against time, as in the paper's
30 s sums) and ``<prefix>_amplitude.png`` (log-binned density and CCDF of the events' peak
amplitudes with the fitted truncated power law and its range).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from aekit.report import analysis, figures, load_run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("outdir", help="directory written by 'aekit process'")
    ap.add_argument("--prefix", default="fig", help="prefix of the PNG files")
    args = ap.parse_args()

    run = load_run(args.outdir, truth=False)
    p = figures.save_png(figures.activity_figure(run.activity), f"{args.prefix}_activity.png")
    print(f"activity: {p}")
    table, name = (run.events, "events") if not run.events.empty else (run.hits, "hits")
    res = analysis.fit_column(table, "amplitude_v", table=name, unit="V", xmin="auto",
                              xmax="auto", bootstrap=0)
    fig = figures.distribution_figure(res.values, res.fit, quantity="peak amplitude",
                                      unit="V", db_axis=True)
    p = figures.save_png(fig, Path(f"{args.prefix}_amplitude.png"))
    if res.fit is not None:
        print(f"amplitude exponent {res.fit.alpha:.3f} [{res.fit.ci_low:.3f}, "
              f"{res.fit.ci_high:.3f}] on {res.fit.n_tail} of {res.fit.n} {name}")
    else:
        print(f"no fit: {res.error}")
    print(f"amplitude: {p}")


if __name__ == "__main__":
    main()
