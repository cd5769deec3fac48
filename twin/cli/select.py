"""``twin select``: a selection task's candidates on a local process pool or on
Ray, ranked against its requirements (the paper's pre-selection tool)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from twin.cli.common import add_executor_arguments, at_least, unit_progress


def cmd_select(args: argparse.Namespace) -> int:
    import twin.api

    at_least(args.workers, 1, "--workers")
    start = time.perf_counter()
    progress = unit_progress(args.task)

    try:
        done = twin.api.select(args.task, args.out, workers=args.workers, ray=args.ray,
                               resume=args.resume, force=args.force, progress=progress)  # fmt: skip
    except KeyboardInterrupt:
        print(
            f"\ntwin select: interrupted; the units done so far are in {Path(args.out) / 'units'}:"
            f" twin select {args.task} --out {args.out} --resume runs the rest",
            file=sys.stderr,
        )
        return 130
    best = (f"{len(done.selected)} meet every requirement, the best {done.selected[0]}"
            if done.selected else "none meets every requirement")  # fmt: skip
    print(f"{done.task}: {done.candidates} candidates ({done.units} units) in "
          f"{time.perf_counter() - start:.0f} s; {best}; {done.report}")  # fmt: skip
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "select", help="rank the candidate tracking systems of a task against its requirements"
    )
    p.add_argument("task", help='a task file (kind = "task") or a shipped task\'s id (select-*)')
    p.add_argument("--out", required=True, help="the selection's folder")
    add_executor_arguments(p, "the candidates' units")
    p.add_argument("--resume", action="store_true", help="run the units --out lacks")
    p.add_argument("--force", action="store_true", help="write into a non-empty --out")
    p.set_defaults(func=cmd_select)
