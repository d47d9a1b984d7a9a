"""A picture of a report: its figures tiled into one PNG (for a README, without a browser).

    python -m aekit.report.snapshot DIR/report.json -o docs/report.png

Headless browsers are not a dependency of aekit; this composite shows the same figures the
HTML embeds, in the page's order, two per row.
"""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from aekit.errors import InputError
from aekit.report.figures import save_png

__all__ = ["composite", "snapshot"]

ORDER = ("amplitude", "exponents", "activity", "strain", "energy", "truth", "waveforms")


def composite(pngs: Sequence[Path], out: str | os.PathLike[str], *, title: str = "",
              ncol: int = 2, width_in: float = 16.0) -> Path:
    """Tile PNG files into one image (``ncol`` per row, aspect ratios kept)."""
    import matplotlib.image as mpimg

    imgs = [mpimg.imread(p) for p in pngs]
    if not imgs:
        raise InputError("no figure to tile")
    rows = [imgs[i:i + ncol] for i in range(0, len(imgs), ncol)]
    # each row as tall as its tallest image scaled to the column width
    heights = [max(im.shape[0] / im.shape[1] for im in r) * width_in / ncol for r in rows]
    top = 0.5 if title else 0.0
    fig = Figure(figsize=(width_in, sum(heights) + top))
    total = sum(heights) + top
    y = total - top
    for r, h in zip(rows, heights, strict=True):
        y -= h
        for j, im in enumerate(r):
            ax = fig.add_axes((j / ncol, y / total, 1 / ncol, h / total))
            ax.imshow(np.asarray(im), interpolation="antialiased")
            ax.set_axis_off()
    if title:
        fig.text(0.01, 1 - 0.25 / total, title, fontsize=14, va="center", weight="bold")
    return save_png(fig, out)


def snapshot(report_json: str | os.PathLike[str], out: str | os.PathLike[str]) -> Path:
    """Composite of the figures listed in a report's JSON (written next to it)."""
    path = Path(report_json)
    if not path.is_file():
        raise InputError(f"{path}: no such report JSON")
    rep = json.loads(path.read_text())
    figs = rep.get("figures", {})
    names = [n for n in ORDER if n in figs] + [n for n in figs if n not in ORDER]
    pngs = [path.parent / figs[n] for n in names]
    h = rep.get("run", {}).get("counts", {})
    title = (f"aekit report — {h.get('hits', '?')} hits, {h.get('events', '?')} events "
             f"(figures of {path.with_suffix('.html').name})")
    return composite(pngs, out, title=title)


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description="Tile a report's figures into one PNG.")
    ap.add_argument("report_json")
    ap.add_argument("-o", "--output", required=True)
    args = ap.parse_args(argv)
    print(snapshot(args.report_json, args.output))


if __name__ == "__main__":
    main()
