"""The ``aekit`` command line: one module per subcommand, each with ``register`` and ``run``.

Errors of the :mod:`aekit.errors` hierarchy become one line on stderr and exit code 2;
``--debug`` shows the traceback instead. Exit codes: 0 success, 2 bad arguments or unusable
input, 3 a batch finished but some inputs failed.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from aekit import __version__
from aekit.errors import AekitError

SUBCOMMANDS = ("simulate", "curve", "synth", "process", "fit", "report", "demo")

EXIT_OK = 0
EXIT_USAGE = 2
EXIT_PARTIAL = 3


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error in one line (plus the usage) and exit code 2."""


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="aekit",
        description=(
            "Acoustic-emission avalanche statistics: simulate the force-chain damage model, "
            "write synthetic recorder files, process recorder files into hits, events and "
            "activity, fit power-law exponents and report them against delta = 1.15."
        ),
    )
    parser.add_argument("--version", action="version", version=f"aekit {__version__}")
    parser.add_argument(
        "--debug", action="store_true", help="show the full traceback of an error"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in SUBCOMMANDS:
        module = importlib.import_module(f"aekit.cli.{name}")
        p = module.register(sub)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``aekit`` console script; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code = args._run(args)
    except AekitError as exc:
        if args.debug:
            raise
        print(f"aekit {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"aekit {args.command}: interrupted", file=sys.stderr)
        return 130
    except MemoryError as exc:  # absurd sizes (--N0 1e11): a usage error, not a bug
        if args.debug:
            raise
        print(f"aekit {args.command}: error: not enough memory ({exc}); reduce the problem size "
              "(N0, K, number or length of inputs)", file=sys.stderr)
        return EXIT_USAGE
    except Exception as exc:  # a bug: still one line unless --debug
        if args.debug:
            raise
        print(
            f"aekit {args.command}: internal error: {type(exc).__name__}: {exc} "
            "(rerun with --debug for the traceback and please report it)",
            file=sys.stderr,
        )
        return 1
    return EXIT_OK if code is None else int(code)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
