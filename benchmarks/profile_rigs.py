"""Two realistic profiles side by side beside the paper: the folders of ``twin bench
--scenario OLD --rigs N`` and ``... NEW --rigs N`` read from their rigs.json: the
paper comparison's counts, the rankings, each method's overall cells, and the cells
that crossed the x2 line (docs/physically-based-frames.md: v3 against v4, MuJoCo's
frames against path-traced ones; docs/real-cameras.md: v3 against v5, SGBM's whole
pixels against the refined match).

``python benchmarks/profile_rigs.py OLD_DIR NEW_DIR [--docs NAME]``
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import record  # noqa: E402

from twin.reference import read_reference  # noqa: E402
from twin.report import paper  # noqa: E402
from twin.report.rigs import lookup_of  # noqa: E402

COUNTS = (
    ("overall_within_x2", "overall cells within x2 of the paper"),
    ("overall_in_band", "overall cells whose paper value lies in the rigs' 5-95 % band"),
    ("per_configuration_tre_toe_within_x2", "per-configuration TRE and TOE within x2"),
    ("all_within_x2", "all comparable cells within x2"),
)


def read(folder: Path) -> tuple[dict, list[paper.Cell], int]:
    """A ``--rigs`` folder's summary, its paper cells and how many rigs it ran."""
    summary = json.loads((folder / "rigs.json").read_text())
    rigs = sorted(p for p in folder.iterdir() if (p / "run.json").is_file())
    bound = read_reference(rigs[0], summary["paper"]["reference"])
    return summary, paper.cells(bound.table, lookup_of(summary)), len(rigs)


def said(ranking: dict) -> str:
    if ranking.get("twin") is None:
        return "n/a"
    return f"method {ranking['twin']} ({'agrees' if ranking['agrees'] else 'differs'})"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("old", type=Path, help="twin bench --scenario OLD --rigs N")
    ap.add_argument("new", type=Path, help="twin bench --scenario NEW --rigs N")
    ap.add_argument("--docs", metavar="NAME", help="write benchmarks/results/NAME.md")
    args = ap.parse_args()
    (s_old, c_old, n_old), (s_new, c_new, n) = read(args.old), read(args.new)
    if n_old != n:
        sys.exit(f"profile_rigs: {args.old} has {n_old} rigs and {args.new} {n}: "
                 "expected the same rigs on both")  # fmt: skip
    a, b = s_old["scenario"], s_new["scenario"]
    rows = []
    for key, label in COUNTS:
        x, y = s_old["paper"]["summary"][key], s_new["paper"]["summary"][key]
        rows.append([label, f"{x['yes']} of {x['judged']}", f"{y['yes']} of {y['judged']}"])
    lines = [f"On {n} rigs each (rig seeds 1-{n}), the paper's cells:", ""]
    lines += record.table(["", a, b], rows)
    ranks = {r["ranking"]: r for r in s_old["paper"]["rankings"]}
    rows = [[r["ranking"], f"method {r['paper']}", said(ranks.get(r["ranking"], {})), said(r)]
            for r in s_new["paper"]["rankings"]]  # fmt: skip
    lines += ["", "The rankings:", ""]
    lines += record.table(["ranking", "paper", a, b], rows)
    by_old = {(c.table, c.metric, c.method, c.config): c for c in c_old}
    rows = []
    for c in c_new:
        o = by_old.get((c.table, c.metric, c.method, c.config))
        if not c.overall or c.twin is None or o is None or o.twin is None:
            continue
        rows.append([c.metric.upper(), f"method {c.method}", f"{c.paper:.2f} {c.unit}",
                     f"{o.twin:.2f} ({o.p05:.2f}-{o.p95:.2f})", f"{o.ratio:.2f}",
                     f"{c.twin:.2f} ({c.p05:.2f}-{c.p95:.2f})", f"{c.ratio:.2f}"])  # fmt: skip
    lines += ["", "Each method's overall cells (the twin's median of the rigs, its 5-95 % band, "
              "and twin / paper):", ""]  # fmt: skip
    lines += record.table(["metric", "method", "paper", a, "ratio", b, "ratio"], rows)
    moved = []
    for c in c_new:
        o = by_old.get((c.table, c.metric, c.method, c.config))
        if o is None or o.within_x2 is None or c.within_x2 is None or o.within_x2 == c.within_x2:
            continue
        moved.append([c.table, c.metric.upper(), f"method {c.method}", c.config,
                      f"{o.ratio:.2f}", f"{c.ratio:.2f}"])  # fmt: skip
    into = sum(1 for r in moved if 0.5 <= float(r[-1]) <= 2)
    lines += ["", f"The cells that crossed the x2 line: {into} into it, {len(moved) - into} out "
              "of it:", ""]  # fmt: skip
    if moved:
        lines += record.table(["table", "metric", "method", "configuration", f"ratio {a}",
                               f"ratio {b}"], moved)  # fmt: skip
    else:
        lines += ["none."]
    dynamic = [(t, k) for t in s_old["trackers"] for k in s_old["trackers"][t]
               if k.startswith("dynamic/")]  # fmt: skip
    same = sum(s_old["trackers"][t][k]["values"] == s_new["trackers"][t].get(k, {}).get("values")
               for t, k in dynamic)  # fmt: skip
    lines += ["", f"The dynamic test's cells: {same} of {len(dynamic)} the same on every rig."]
    print("\n".join(lines))
    if args.docs:
        record.write(
            args.docs,
            f"python benchmarks/profile_rigs.py OLD NEW --docs {args.docs} (twin bench "
            f"--scenario {a} / {b} --rigs {n})",
            lines,
        )


if __name__ == "__main__":
    sys.exit(main())
