"""``twin sweep``: a study's units on a local process pool, one tidy table."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from twin.cli.common import UsageError, at_least, note, out_dir


def run_unit(scenario, folder: str) -> str:
    """One unit in a worker process: the bench and its results.json (no report: the
    study has its table)."""
    from twin.bench.runner import run_bench
    from twin.report.analysis import analyse

    run_bench(scenario, Path(folder))
    analyse(Path(folder))
    return folder


def cmd_sweep(args: argparse.Namespace) -> int:
    import time

    from twin.bench.study import prepare, run_study, write_table
    from twin.config import plain_values
    from twin.study import read_study

    at_least(args.workers, 1, "--workers")
    study, base = read_study(args.study)
    units, scenarios = prepare(study, base)  # every unit checked before --out is made
    out = Path(args.out)
    if args.resume:
        try:
            held = json.loads((out / "study.json").read_text())
        except (OSError, ValueError):
            raise UsageError(f"--resume: {out} has no readable study.json") from None
        if held.get("study") != plain_values(study):
            raise UsageError(f"--resume: {out} ran another study (or this one changed)")
    else:
        out = out_dir(args.out, args.force)
    n = len(units)
    start = time.perf_counter()

    def progress(done: int, total: int) -> None:
        elapsed = time.perf_counter() - start
        note(f"{study.id}: {done}/{total} units, {elapsed:.0f} s")

    (out / "study.json").write_text(json.dumps({"study": plain_values(study)}, indent=1))
    rows = run_study(units, scenarios, out, run_unit, args.workers, progress)
    csv_path, parquet = write_table(rows, out)
    print(f"{study.id}: {n} units on {args.workers} workers in "
          f"{time.perf_counter() - start:.0f} s; {csv_path} and {parquet}")  # fmt: skip
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="run a study's units on a local process pool")
    p.add_argument("study", help='a study file (kind = "study") or a shipped study\'s name')
    p.add_argument("--out", required=True, help="the study's folder")
    p.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    p.add_argument("--resume", action="store_true", help="run the units --out lacks")
    p.add_argument("--force", action="store_true", help="write into a non-empty --out")
    p.set_defaults(func=cmd_sweep)
