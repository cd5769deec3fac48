"""`twin bench`'s real-time factor in one process and on the process pool, side by side.

Runs a bench scenario (default the full paper protocol, paper-v1) in this process
(``--workers 1``: the runner before it had an executor) and on 2 pool workers,
then prints each run's wall time and real-time factor (protocol seconds over
wall seconds), the speed-up, and whether the two frames.csv agree row for row
(the timing column aside).  The ``--quick`` protocol's whole command, start to
report, is timed as a user runs it.  ``--single-threaded`` runs the same with
llvmpipe rendering on one thread per process (``LP_NUM_THREADS=0``): by
default one process already renders on both cores, which caps what a second
worker adds; single-threaded, the runs show how the pool itself scales.
Run headless: ``MUJOCO_GL=egl python benchmarks/bench_workers.py [--scenario quick-v1]``.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import record  # noqa: E402  (this folder's: the machine line)


def frames(run: Path) -> list[dict]:
    with open(run / "frames.csv") as f:
        return [{k: v for k, v in r.items() if k != "track_ms"} for r in csv.DictReader(f)]


def bench(args: list[str], out: Path, env: dict | None = None) -> tuple[float, dict]:
    """The whole command's wall time (s) and its run.json."""
    start = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "twin.cli", "-q", "bench", *args, "--out", str(out)],
        check=True,
        env=env,
        stdout=subprocess.DEVNULL,
    )
    return time.perf_counter() - start, json.loads((out / "run.json").read_text())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper-v1")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument(
        "--single-threaded",
        action="store_true",
        help="llvmpipe on one thread per process (LP_NUM_THREADS=0)",
    )
    parser.add_argument("--no-quick", action="store_true", help="skip timing --quick")
    parser.add_argument(
        "--docs", action="store_true", help="also write benchmarks/results/workers.md"
    )
    args = parser.parse_args()
    rows: list[list[object]] = []
    env = {**os.environ, "LP_NUM_THREADS": "0"} if args.single_threaded else None
    threads = "llvmpipe single-threaded" if args.single_threaded else "llvmpipe's default threads"
    print(f"machine: {record.machine()}; {threads}; scenario {args.scenario}")
    print(f"{'run':<28}{'command s':>10}{'runner s':>10}{'RTF':>7}{'speed-up':>10}")
    with tempfile.TemporaryDirectory() as tmp:
        runs = {}
        for w in args.workers:
            out = Path(tmp) / f"w{w}"
            wall, meta = bench(["--scenario", args.scenario, "--workers", str(w)], out, env)
            runs[w] = (out, meta)
            speed = runs[args.workers[0]][1]["wall_s"] / meta["wall_s"]
            print(
                f"{f'{w} worker(s)':<28}{wall:>10.1f}{meta['wall_s']:>10.1f}"
                f"{meta['real_time_factor']:>7.2f}{speed:>9.2f}x"
            )
            rows.append(
                [
                    f"{args.scenario}, {w} worker(s)",
                    f"{wall:.1f}",
                    f"{meta['wall_s']:.1f}",
                    f"{meta['real_time_factor']:.2f}",
                    f"{speed:.2f}x",
                ]
            )
        first = runs[args.workers[0]][0]
        same = all(frames(first) == frames(out) for out, _ in runs.values())
        print(f"frames.csv identical on every worker count: {same}")
        if not args.no_quick:
            wall, meta = bench(["--quick"], Path(tmp) / "quick", env)
            print(
                f"`twin bench --quick` ({meta['executor']['workers']} workers), start to report: "
                f"{wall:.1f} s (runner {meta['wall_s']:.1f} s, RTF {meta['real_time_factor']:.2f})"
            )
            rows.append(
                [
                    f"`twin bench --quick` ({meta['executor']['workers']} workers)",
                    f"{wall:.1f}",
                    f"{meta['wall_s']:.1f}",
                    f"{meta['real_time_factor']:.2f}",
                    "",
                ]
            )
    if args.docs:
        record.write(
            "workers",
            f"MUJOCO_GL=egl python benchmarks/bench_workers.py --scenario {args.scenario}",
            [
                f"Wall time of the whole command and of the runner, the real-time factor (protocol "
                f"seconds over wall seconds) and the speed-up over one worker ({threads}); "
                f"frames.csv identical on every worker count: {same}.",
                "",
                *record.table(
                    ["run", "command s", "runner s", "real-time factor", "speed-up"], rows
                ),
            ],
        )


if __name__ == "__main__":
    main()
