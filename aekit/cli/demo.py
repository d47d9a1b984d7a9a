"""``aekit demo``: simulate -> synth -> process -> fit -> report on built-in defaults."""

from __future__ import annotations

from aekit.cli._common import FMT, not_available


def register(sub):
    p = sub.add_parser(
        "demo",
        help="run the whole chain on built-in defaults",
        description="Simulate the paper preset, synthesize recordings, process them, fit the "
        "amplitude exponent and write a report.",
        formatter_class=FMT,
    )
    p.add_argument("-o", "--output", required=True, help="output directory")
    p.add_argument("--seed", type=int, default=1, help="random seed")
    return p


def run(args) -> int:
    not_available("demo", 7)
    return 2
