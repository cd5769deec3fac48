"""``twin sweep``: a study's units on a local process pool or on Ray, one tidy table."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from twin.cli.common import (
    UsageError,
    add_executor_arguments,
    at_least,
    executor_of,
    note,
    out_dir,
)


def run_unit(scenario, folder: str) -> str:
    """One unit in a worker process: the bench and its results.json (no report: the
    study has its table).  The folder is cleared first: a unit whose worker died, or
    that a stopped study left half-way, runs again from its start."""
    import shutil

    from twin.bench.runner import run_bench
    from twin.report.analysis import analyse

    shutil.rmtree(folder, ignore_errors=True)
    run_bench(scenario, Path(folder))
    analyse(Path(folder))
    return folder


def cmd_sweep(args: argparse.Namespace) -> int:
    import time

    from twin.bench.executors import UnitFailed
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
    first: list[int] = []

    def progress(done: int, total: int) -> None:
        elapsed = time.perf_counter() - start
        if not first:
            first.append(done)  # units already complete (a resume) do not count for the ETA
        ran = done - first[0]
        eta = f", ETA {elapsed / ran * (total - done):.0f} s" if ran and done < total else ""
        note(f"{study.id}: {done}/{total} units, {elapsed:.0f} s{eta}")

    (out / "study.json").write_text(json.dumps({"study": plain_values(study)}, indent=1))
    executor = executor_of(args)
    try:
        rows = run_study(units, scenarios, out, run_unit, executor, progress)
    except UnitFailed as e:
        raise UsageError(f"{e}; the units done so far are in {out / 'units'}") from None
    except KeyboardInterrupt:
        print(
            f"\ntwin sweep: interrupted; the units done so far are in {out / 'units'}: "
            f"twin sweep {args.study} --out {out} --resume runs the rest",
            file=sys.stderr,
        )
        return 130
    finally:
        executor.close()
    csv_path, parquet = write_table(rows, out)
    from twin.report.study import write_study_report

    folders = [out / "units" / u.name for u in units]
    _, page = write_study_report(out, study, rows, folders)
    where = f"Ray ({args.ray or 'local'})" if args.ray is not None else f"{args.workers} workers"
    print(f"{study.id}: {n} units on {where} in {time.perf_counter() - start:.0f} s; "
          f"{csv_path}, {parquet} and {page}")  # fmt: skip
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="run a study's units on a local process pool or Ray")
    p.add_argument("study", help='a study file (kind = "study") or a shipped study\'s name')
    p.add_argument("--out", required=True, help="the study's folder")
    add_executor_arguments(p, "the study's units")
    p.add_argument("--resume", action="store_true", help="run the units --out lacks")
    p.add_argument("--force", action="store_true", help="write into a non-empty --out")
    p.set_defaults(func=cmd_sweep)
