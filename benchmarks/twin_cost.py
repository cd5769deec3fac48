"""What the twin costs beside what it tests, before and after a change, side by side.

Each case runs ``twin bench`` twice in this one run: with the code of ``--before``
(a git revision, checked out in a temporary worktree, run there with its own
models and scenarios) and with this checkout's.  For each:
the command's wall time, the runner's real-time factor (protocol seconds over its
wall seconds, as `twin bench` prints it), the trackers' own time summed from
frames.csv's ``track_ms``, and the twin's own cost: wall time x the cores in use
minus the trackers' time, over the trackers' time.  frames.csv of the two (every
column but ``track_ms``) must be identical: these are speed-ups, not changes.

    MUJOCO_GL=egl python benchmarks/twin_cost.py --before bb097b3 [--full] [--repeat N] [--docs]

``--full`` adds the paper's whole protocol (paper-v1, about 3 minutes a run here)
and the realistic rig's (paper-rig, about 4).  Three cases time a unit of other
commands: a study's (``twin sweep smoke-study-v1``, its four units' frames.csv as
before), an evaluation of ``twin calibrate`` (three on the realistic rig at the
command's defaults, their objectives and the fitted profile as before) and a rig
of ``twin bench --rigs 3`` at the quick size (every rig's frames.csv as before);
each as the command's wall time over its units, start-up included.  This
machine's speed drifts by more than some changes gain: ``--repeat N`` runs each
case N times with each code, taking turns, and shows each side's fastest.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from record import write  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
#: The realistic rig at the quick protocol's size (static 20 frames, a 4 s loop).
RIG_QUICK = """kind = "bench"
base = "paper-rig-matcher-v3"
id = "rig-quick"
description = "the realistic rig at the quick protocol's size"

[static]
frames = 20

[dynamic]
duration = 4.0
"""


def frames_digest(run: Path) -> str:
    """SHA-256 of frames.csv without its timing column."""
    h = hashlib.sha256()
    with open(run / "frames.csv", newline="") as f:
        for row in csv.DictReader(f):
            row.pop("track_ms", None)
            h.update(repr(sorted(row.items())).encode())
    return h.hexdigest()


def trackers_s(run: Path) -> float:
    with open(run / "frames.csv", newline="") as f:
        return sum(float(r["track_ms"] or 0.0) for r in csv.DictReader(f)) / 1e3


def _python(args: list[str], code: Path | None) -> subprocess.CompletedProcess:
    """``python <args>`` on ``code`` (a checkout; None: this one), in that checkout's
    folder: ``-m`` and ``-c`` put the folder first on the path, so a command started
    in this checkout would import this checkout's twin whatever PYTHONPATH says."""
    root = code if code is not None else ROOT
    env = {**os.environ, "PYTHONPATH": f"{root}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    return subprocess.run([sys.executable, *args], env=env, cwd=root, capture_output=True,
                          text=True, check=True)  # fmt: skip


def _run(command: list[str], code: Path | None) -> tuple[float, str]:
    """``python -m twin -q <command>`` on ``code``: wall s, stdout."""
    start = time.perf_counter()
    done = _python(["-m", "twin", "-q", *command], code)
    return time.perf_counter() - start, done.stdout


def bench(args: list[str], out: Path, code: Path | None) -> dict:
    wall, stdout = _run(["bench", *args, "--out", str(out)], code)
    rtf = float(re.search(r"real-time factor ([0-9.]+)", stdout)[1])
    cores = min(os.cpu_count() or 1, 2)
    tracked = trackers_s(out)
    return {"wall": wall, "rtf": rtf, "trackers": tracked,
            "own": (wall * cores - tracked) / tracked, "digest": frames_digest(out)}  # fmt: skip


def imported_from(code: Path | None) -> Path:
    """Where ``_run`` on ``code`` imports the twin from (checked before anything is timed)."""
    done = _python(["-c", "import twin; print(twin.__file__)"], code)
    return Path(done.stdout.strip()).parent.parent


def study_unit(out: Path, code: Path | None) -> dict:
    """``twin sweep smoke-study-v1``: wall s per unit, its units' frames.csv digest."""
    wall, _ = _run(["sweep", "smoke-study-v1", "--out", str(out)], code)
    units = sorted((out / "units").iterdir())
    digest = hashlib.sha256("".join(frames_digest(u) for u in units).encode()).hexdigest()
    return {"wall": wall, "units": len(units), "digest": digest}


def calibrate_evaluation(out: Path, code: Path | None, evaluations: int = 3) -> dict:
    """``twin calibrate`` (paper-reference-v2, paper-rig, 2 rigs x 5 frames): wall s per
    evaluation; the digest of what it prints of the fit and of the fitted profile."""
    profile = out / "fitted.toml"
    out.mkdir(parents=True, exist_ok=True)
    wall, stdout = _run(["calibrate", "--reference", "paper-reference-v2", "--out", str(profile),
                         "--evaluations", str(evaluations)], code)  # fmt: skip
    # the fit's objective, magnitudes and residuals, not where it wrote them
    printed = "".join(line for line in stdout.splitlines(True) if not line.startswith("wrote "))
    text = printed + profile.read_text()
    return {"wall": wall, "units": evaluations, "digest": hashlib.sha256(text.encode()).hexdigest()}


def rigs_unit(out: Path, code: Path | None, rigs: int = 3) -> dict:
    """``twin bench --rigs 3`` on the realistic rig at the quick size: wall s per rig;
    the digest of every rig's frames.csv."""
    scenario = out.parent / f"{out.name}.toml"
    scenario.write_text(RIG_QUICK)
    wall, _ = _run(["bench", "--scenario", str(scenario), "--rigs", str(rigs), "--out", str(out)],
                   code)  # fmt: skip
    runs = sorted(out.glob("rig-*"))
    digest = hashlib.sha256("".join(frames_digest(r) for r in runs).encode()).hexdigest()
    return {"wall": wall, "units": len(runs), "digest": digest}


def side_by_side(
    measure: Callable[[Path, Path | None], dict], out: Path, before: Path, repeat: int
) -> tuple[dict, dict]:
    """``measure(folder, code)`` with the code before and with this checkout's, taking
    turns ``repeat`` times (this machine's speed drifts): each side's fastest run, the
    second's ``same`` whether every run's output was the same."""
    runs: dict[str, list[dict]] = {"before": [], "after": []}
    for k in range(repeat):
        for name, code in (("before", before), ("after", None)):
            folder = out / f"{name}-{k}"
            folder.parent.mkdir(parents=True, exist_ok=True)
            runs[name].append(measure(folder, code))
            shutil.rmtree(folder, ignore_errors=True)
    old, new = (min(r, key=lambda run: run["wall"]) for r in runs.values())
    new["same"] = len({run["digest"] for r in runs.values() for run in r}) == 1
    return old, new


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--before", required=True, help="the git revision to compare with")
    p.add_argument("--full", action="store_true", help="add paper-v1 and paper-rig")
    p.add_argument(
        "--repeat",
        type=int,
        default=1,
        help="runs of each case with each code, taking turns; the fastest counts",
    )
    p.add_argument("--docs", action="store_true", help="write benchmarks/results/twin_cost.md")
    a = p.parse_args()
    with tempfile.TemporaryDirectory(prefix="twin-cost-") as tmp:
        tmp = Path(tmp)
        before = tmp / "before"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(before),
                        a.before], check=True, capture_output=True)  # fmt: skip
        try:
            for code, want in ((before, before), (None, ROOT)):
                if imported_from(code).resolve() != want.resolve():
                    raise SystemExit(f"the twin imported for {want} is {imported_from(code)}")
            (tmp / "rig-quick.toml").write_text(RIG_QUICK)
            cases = [
                ("`twin bench --quick`", ["--quick"]),
                ("realistic rig, quick size", ["--scenario", str(tmp / "rig-quick.toml")]),
            ]
            if a.full:
                cases += [
                    ("paper-v1 (full protocol)", ["--scenario", "paper-v1"]),
                    ("paper-rig (full protocol, one rig)", ["--scenario", "paper-rig"]),
                ]
            lines = [
                "| case | code | command s | real-time factor | trackers s | twin's own "
                "cost / trackers' | frames.csv as before |",
                "|---|---|---|---|---|---|---|",
            ]
            for i, (label, args) in enumerate(cases):
                old, new = side_by_side(lambda out, code, args=args: bench(args, out, code),
                                        tmp / f"case{i}", before, a.repeat)  # fmt: skip
                for name, r in (("before", old), ("after", new)):
                    same = "" if name == "before" else str(new["same"])
                    lines.append(f"| {label} | {name} | {r['wall']:.1f} | {r['rtf']:.2f} | "
                                 f"{r['trackers']:.1f} | {r['own']:.2f} | {same} |")  # fmt: skip
                print(lines[-2], lines[-1], sep="\n", flush=True)
            lines += [
                "",
                "| unit | code | command s | units | s per unit | output as before |",
                "|---|---|---|---|---|---|",
            ]
            units = (
                ("a study's unit (`twin sweep smoke-study-v1`)", study_unit),
                ("a `twin calibrate` evaluation", calibrate_evaluation),
                ("a rig of `twin bench --rigs 3` (the rig at quick size)", rigs_unit),
            )
            for label, measure in units:
                old, new = side_by_side(measure, tmp / measure.__name__, before, a.repeat)
                for name, r in (("before", old), ("after", new)):
                    same = "" if name == "before" else str(new["same"])
                    lines.append(f"| {label} | {name} | {r['wall']:.1f} | {r['units']} | "
                                 f"{r['wall'] / r['units']:.2f} | {same} |")  # fmt: skip
                print(lines[-2], lines[-1], sep="\n", flush=True)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                            str(before)], check=False, capture_output=True)  # fmt: skip
    command = (
        f"MUJOCO_GL=egl python benchmarks/twin_cost.py --before {a.before}"
        + (" --full" if a.full else "")
        + (f" --repeat {a.repeat}" if a.repeat > 1 else "")
    )
    turns = (
        f"taking turns {a.repeat} times, the fastest of each shown"
        if a.repeat > 1
        else ("one after the other")
    )
    intro = (f"Each case run with the code of the revision before and with this checkout's, "
             f"{turns}; the twin's own cost is the command's wall time x the 2 cores minus "
             "the trackers' summed time, over the trackers' time.")  # fmt: skip
    print("\n".join([intro, "", *lines]))
    if a.docs:
        write("twin_cost", command, [intro, "", *lines])


if __name__ == "__main__":
    main()
