"""``twin report`` and ``twin compare``: results and report of run folders."""

from __future__ import annotations

import argparse
from pathlib import Path

from twin.cli.common import UsageError, out_file
from twin.output import write_text

#: the figure files `twin compare --figure` writes (matplotlib picks by the suffix)
FIGURE_FORMATS = (".png", ".svg", ".pdf")


def cmd_report(args: argparse.Namespace) -> int:
    import twin.api

    md, page = twin.api.report(args.run_dir)  # a damaged folder: an error before any write
    print(f"wrote {md} and {page}")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    import json

    from twin.report.compare import compare_data, plain_json, render_markdown, write_figure
    from twin.run_folder import read_run

    if len(args.runs) < 2:
        raise UsageError(f"compare needs two runs or more: {len(args.runs)} given")
    for run in args.runs:
        read_run(Path(run))
        if not (Path(run) / "results.json").is_file():
            raise UsageError(f"{run}: no results.json; `twin report {run}` makes it")
    inputs = [Path(r) / name for r in args.runs for name in ("run.json", "results.json")]
    given = ((args.out, "--out"), (args.figure, "--figure"))
    outs = [out_file(p, inputs, flag) for p, flag in given if p]
    if args.out and Path(args.out).suffix.lower() == ".json" and not args.json:
        raise UsageError(f"--out {args.out}: a .json file holds the comparison as JSON: add "
                         "--json, or name a .md file")  # fmt: skip
    if args.figure and Path(args.figure).suffix.lower() not in FIGURE_FORMATS:
        raise UsageError(f"--figure {args.figure}: expected a {', '.join(FIGURE_FORMATS)} file")
    data = compare_data([Path(r) for r in args.runs])
    text = json.dumps(plain_json(data), indent=1) + "\n" if args.json else render_markdown(data)
    print(text, end="")
    if args.out:
        write_text(outs[0], text)
    if args.figure:
        write_figure(data, outs[-1])
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("report", help="recompute results.json and the report of a run folder")
    p.add_argument("run_dir", help="a run folder of `twin bench`")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser(
        "compare",
        help="runs side by side, each against the first (sim and hardware, settings, rigs)",
    )
    p.add_argument("runs", nargs="+", metavar="RUN", help="run folders; each against the first")
    p.add_argument("--out", help="also write the table (or the JSON) to this file")
    p.add_argument("--json", action="store_true", help="print JSON instead of the table")
    p.add_argument("--figure", help="write grouped bars of TRE, TOE and TJM (PNG)")
    p.set_defaults(func=cmd_compare)
