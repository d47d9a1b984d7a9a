"""``aekit demo``: simulate -> synth -> process -> fit -> report on built-in defaults."""

from __future__ import annotations

from aekit.cli._common import FMT, positive_int


def register(sub):
    from aekit.report.demo import DEMO_DEFAULTS, SMALL_N0

    p = sub.add_parser(
        "demo",
        help="run the whole chain on built-in defaults",
        description="Simulate the paper preset, synthesize recordings, process them, fit the "
        "amplitude exponent and write a report (DIR/report.html).",
        formatter_class=FMT,
    )
    p.add_argument("-o", "--output", required=True, help="output directory")
    p.add_argument("--seed", type=int, default=1, help="random seed")
    size = p.add_mutually_exclusive_group()
    size.add_argument("--n0", type=positive_int, default=None,
                      help="number of force lines N0 (None: the paper preset's 784)")
    size.add_argument("--small", action="store_true",
                      help=f"reduced size for a quick check (N0 = {SMALL_N0})")
    p.add_argument("--snr-db", type=float, default=DEMO_DEFAULTS["snr_db"],
                   help="SNR of the synthetic recordings, dB")
    p.add_argument("--bootstrap", type=int, default=DEMO_DEFAULTS["bootstrap"],
                   help="bootstrap replicates of the goodness-of-fit p-values")
    p.add_argument("--quiet", action="store_true", help="print only the final lines")
    return p


def run(args) -> int:
    from aekit.errors import ParameterError
    from aekit.report.demo import SMALL_N0, run_demo

    if args.bootstrap < 0:
        raise ParameterError(f"--bootstrap: must be >= 0, got {args.bootstrap}")
    n0 = SMALL_N0 if args.small else args.n0
    res = run_demo(args.output, n0=n0, seed=args.seed, snr_db=args.snr_db,
                   bootstrap=args.bootstrap, progress=None if args.quiet else _say)
    h = res["headline"]
    print(f"report: {res['report']}")
    print(f"numbers: {res['json']}")
    line = f"events: {h['events']} (hits: {h['hits']})"
    if h.get("events_true") is not None:
        line += f"; true events recorded: {h['events_true']}"
    print(line)
    if h["alpha"] is None:
        print(f"amplitude exponent: no fit ({h['fit_error']})")
    else:
        word = "consistent" if h["consistent"] else "NOT consistent"
        print(f"amplitude exponent: {h['alpha']:.3f} +- {h['sigma']:.3f} "
              f"[{h['ci_low']:.3f}, {h['ci_high']:.3f}]; {word} with delta = "
              f"{h['reference']} +- {h['reference_err']} (z = {h['z']:+.2f})")
        if h.get("alpha_true") is not None:
            print(f"same fit on the true event amplitudes: {h['alpha_true']:.3f}")
    print(f"time: {res['timings_s']['total']:.1f} s; written: {res['bytes'] / 2**20:.1f} MB")
    return 0


def _say(msg: str) -> None:
    print(msg, flush=True)
