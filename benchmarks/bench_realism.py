"""What a realistic rig costs over the ideal twin on the whole paper protocol.

Runs `twin bench` on the ideal twin (paper-v1: the sensor model, no `[realism]`)
and on a realistic rig (paper-rig-matcher-v1, rig instance 1: every error source
on, depth from the stereo matcher, sub-frames where the tool moves), the same
protocol (5 x 300 static frames, the 20 s loop, 5 trackers) on the same workers,
side by side in one run, and prints each run's wall time, frames and seconds per
frame, and the realistic rig's cost per frame over the ideal one.
Run headless: ``MUJOCO_GL=egl python benchmarks/bench_realism.py [--workers N]``.
"""

from __future__ import annotations

import argparse
import csv
import os
import tempfile
from pathlib import Path

from bench_workers import bench

os.environ.setdefault("MUJOCO_GL", "egl")

import record  # noqa: E402  (this folder's: the machine line)


def frame_count(run: Path) -> int:
    with open(run / "frames.csv") as f:
        return sum(1 for _ in csv.DictReader(f))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ideal", default="paper-v1")
    parser.add_argument("--realistic", default="paper-rig-matcher-v1")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    print(f"machine: {record.machine()}; {args.workers} workers")
    print(f"{'run':<34}{'command s':>10}{'runner s':>10}{'frames':>8}{'ms/frame':>10}")
    per_frame = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, scenario in (("ideal", args.ideal), ("realistic", args.realistic)):
            out = Path(tmp) / label
            wall, meta = bench(["--scenario", scenario, "--workers", str(args.workers)], out)
            n = frame_count(out)
            per_frame[label] = meta["wall_s"] / n
            print(f"{f'{label} ({scenario})':<34}{wall:>10.1f}{meta['wall_s']:>10.1f}{n:>8}"
                  f"{1e3 * per_frame[label]:>10.1f}")  # fmt: skip
    cost = per_frame["realistic"] / per_frame["ideal"] - 1
    print(f"the realistic rig's cost per frame over the ideal twin: {100 * cost:+.0f}%")


if __name__ == "__main__":
    main()
