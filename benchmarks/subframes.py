"""What the realistic rig's sub-frames cost and what they change, side by side.

A moving tool smears over its exposure: the twin draws a sub-frame every
``[realism.motion] blur_step_px`` of image motion (1 px by default) and blends
them.  Coarser sub-frames would be an approximation that saves renders.  This
runs the realistic rig's dynamic loop (the recommended paper-rig profile, the
20 s loop, every tracker, 2 pool workers) at each blur step, one after the
other, ``--repeat`` times taking turns (this machine's speed drifts), and prints
each step's fastest wall time and real-time factor, and how many of its
results.json cells moved against the 1 px run, the largest relative moves
first.  Run headless:
``MUJOCO_GL=egl python benchmarks/subframes.py [--steps 1 2] [--repeat 2] [--docs]``.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path

from bench_workers import bench

os.environ.setdefault("MUJOCO_GL", "egl")

import record  # noqa: E402  (this folder's: the machine line)

from twin.report.rigs import leaves  # noqa: E402

LOOP = """kind = "bench"
base = "{base}"
id = "subframes-{step:g}"
description = "the realistic rig's dynamic loop, a sub-frame every {step:g} px"
phases = ["dynamic"]

[realism.motion]
blur_step_px = {step}
"""
#: Cells that are counts or timings, not errors.
SKIP = ("frames", "detected", "track_ms_median")


def cells(run: Path) -> dict[str, float]:
    """Every numeric cell of a run's results.json trackers, by its path (as
    ``twin bench --rigs`` gathers them)."""
    trackers = json.loads((run / "results.json").read_text())["trackers"]
    return {p: v for p, v in leaves(trackers).items() if not p.endswith(SKIP)}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--base", default="paper-rig-matcher-v3", help="the realistic profile")
    p.add_argument("--steps", type=float, nargs="+", default=[1.0, 2.0])
    p.add_argument("--workers", type=int, default=2)
    p.add_argument(
        "--repeat", type=int, default=2, help="runs of each step, taking turns; the fastest counts"
    )
    p.add_argument("--docs", action="store_true", help="write benchmarks/results/subframes.md")
    a = p.parse_args()
    lines = [
        f"The dynamic loop of {a.base} on {a.workers} workers, each blur step {a.repeat} "
        "times taking turns, the fastest shown (real-time factor: protocol s over command "
        "s); cells moved: results.json cells that differ from the first step's run.",
        "",
        "| blur step px | command s | real-time factor | cells moved | largest moves |",
        "|---|---|---|---|---|",
    ]
    print(f"machine: {record.machine()}")
    with tempfile.TemporaryDirectory(prefix="twin-subframes-") as tmp:
        walls: dict[float, list[float]] = {step: [] for step in a.steps}
        found: dict[float, tuple[dict[str, float], float]] = {}
        scenarios = {step: Path(tmp) / f"loop-{step:g}.toml" for step in a.steps}
        for step, scenario in scenarios.items():
            scenario.write_text(LOOP.format(base=a.base, step=step))
        for k in range(a.repeat):  # taking turns: this machine's speed drifts
            for step in a.steps:
                out = Path(tmp) / f"run-{step:g}-{k}"
                wall, meta = bench(["--scenario", str(scenarios[step]), "--workers",
                                    str(a.workers)], out)  # fmt: skip
                walls[step].append(wall)
                found.setdefault(step, (cells(out), meta["protocol_s"]))
                print(f"blur step {step:g} px, run {k + 1}: {wall:.1f} s", flush=True)
        first = found[a.steps[0]][0]
        for step in a.steps:
            now, protocol = found[step]
            moves = sorted(
                (((v - first[k]) / abs(first[k]), k) for k, v in now.items()
                 if k in first and first[k] != 0 and v != first[k]),
                key=lambda m: -abs(m[0]),  # the largest first
            )  # fmt: skip
            largest = ", ".join(f"{k} {100 * r:+.0f} %" for r, k in moves[:3])
            wall = min(walls[step])
            lines.append(f"| {step:g} | {wall:.1f} | {protocol / wall:.2f} | "
                         f"{len(moves)} of {len(now)} | {largest} |")  # fmt: skip
    print("\n".join(lines))
    if a.docs:
        steps = " ".join(f"{step:g}" for step in a.steps)
        command = "MUJOCO_GL=egl python benchmarks/subframes.py"
        record.write("subframes", f"{command} --steps {steps} --repeat {a.repeat}", lines)


if __name__ == "__main__":
    main()
