"""``twin report`` and ``twin compare``: results and report of run folders."""

from __future__ import annotations

import argparse
from pathlib import Path

from twin.cli.common import UsageError


def cmd_report(args: argparse.Namespace) -> int:
    from twin.report.analysis import analyse
    from twin.report.document import write_report

    run = Path(args.run_dir)
    analyse(run)  # a damaged run folder is an error before results.json is touched
    md, page = write_report(run)
    print(f"wrote {md} and {page}")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from twin.report.compare import compare_runs
    from twin.run_folder import read_meta

    for run in (args.run_a, args.run_b):
        read_meta(Path(run))
        if not (Path(run) / "results.json").is_file():
            raise UsageError(f"{run}: no results.json; `twin report {run}` makes it")
    text = compare_runs(Path(args.run_a), Path(args.run_b))
    print(text, end="")
    if args.out:
        Path(args.out).write_text(text)
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("report", help="recompute results.json and the report of a run folder")
    p.add_argument("run_dir", help="a run folder of `twin bench`")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("compare", help="two runs side by side (sim against hardware, two settings)")
    p.add_argument("run_a", help="the first run folder")
    p.add_argument("run_b", help="the second run folder")
    p.add_argument("--out", help="also write the table to this file")
    p.set_defaults(func=cmd_compare)
