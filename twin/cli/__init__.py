"""The ``twin`` command line: one module per command group, each a thin layer
over the library (``twin.bench``, ``twin.report``, ``twin.gt``, ...).

Errors in what the user gave (a scenario key, a joint value, a resolution, a
path) print one line and exit with status 2, without a traceback.
"""

from __future__ import annotations

import argparse
import sys

import twin
from twin.cli import (
    bench,
    calibrate,
    characterise,
    common,
    gt,
    hw,
    info,
    render,
    report,
    score,
    sweep,
)
from twin.errors import TwinError, UsageError

COMMAND_GROUPS = (render, bench, report, score, sweep, info, gt, hw, characterise, calibrate)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="twin",
        description="Digital twin and benchmark of marker-based optical tooltip tracking.",
    )
    parser.add_argument("--version", action="version", version=f"twin {twin.__version__}")
    parser.add_argument(
        "-q", "--quiet", action="store_true", help="no progress or notes on stderr (errors print)"
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for group in COMMAND_GROUPS:
        group.add_parsers(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    common.QUIET = args.quiet
    try:
        return args.func(args)
    except (TwinError, FileNotFoundError) as e:
        print(f"twin {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"twin {args.command}: interrupted; what was written is kept", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `twin scenarios | head`: the reader has what it wanted
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


__all__ = ["TwinError", "UsageError", "build_parser", "main"]
