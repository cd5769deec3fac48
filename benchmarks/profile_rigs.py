"""The realistic profile on MuJoCo's frames and on path-traced ones, beside the
paper (docs/physically-based-frames.md): the folders of ``twin bench --scenario
paper-rig-matcher-v3 --rigs 5`` and ``... paper-rig-matcher-v4 --rigs 5`` read
from their rigs.json: the paper comparison's counts, the rankings, and method 1's
(the image target's) orientation error against the paper's, side by side.

``python benchmarks/pbr_rigs.py V3_DIR V4_DIR [--docs]``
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


def read(folder: Path) -> tuple[dict, list[paper.Cell]]:
    summary = json.loads((folder / "rigs.json").read_text())
    rigs = sorted(p for p in folder.iterdir() if (p / "run.json").is_file())
    bound = read_reference(rigs[0], summary["paper"]["reference"])
    return summary, paper.cells(bound.table, lookup_of(summary))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("v3", type=Path, help="twin bench --scenario paper-rig-matcher-v3 --rigs N")
    ap.add_argument("v4", type=Path, help="twin bench --scenario paper-rig-matcher-v4 --rigs N")
    ap.add_argument("--docs", action="store_true", help="write benchmarks/results/pbr_rigs.md")
    args = ap.parse_args()
    (s3, c3), (s4, c4) = read(args.v3), read(args.v4)
    n = len([p for p in args.v4.iterdir() if (p / "run.json").is_file()])
    rows = []
    for key, label in COUNTS:
        a, b = s3["paper"]["summary"][key], s4["paper"]["summary"][key]
        rows.append([label, f"{a['yes']} of {a['judged']}", f"{b['yes']} of {b['judged']}"])
    lines = [f"On {n} rigs each (rig seeds 1-{n}), the paper's cells:", ""]
    lines += record.table(["", "v3 (MuJoCo's frames)", "v4 (static frames path traced)"], rows)
    ranks = {r["ranking"]: r for r in s3["paper"]["rankings"]}
    rows = []
    for r in s4["paper"]["rankings"]:
        old = ranks.get(r["ranking"], {})

        def said(x: dict) -> str:
            if x.get("twin") is None:
                return "n/a"
            return f"method {x['twin']} ({'agrees' if x['agrees'] else 'differs'})"

        rows.append([r["ranking"], f"method {r['paper']}", said(old), said(r)])
    lines += ["", "The rankings:", ""]
    lines += record.table(["ranking", "paper", "v3", "v4"], rows)
    toe = []
    for name, cells in (("v3", c3), ("v4", c4)):
        for c in cells:
            if c.method == 1 and c.metric == "toe" and c.overall and c.twin is not None:
                toe.append([name, f"{c.paper:.2f} {c.unit}", f"{c.twin:.2f} {c.unit}",
                            f"{c.p05:.2f}-{c.p95:.2f}", f"{c.ratio:.2f}"])  # fmt: skip
    lines += ["", "Method 1 (the image target), its orientation error over the configurations:", ""]
    lines += record.table(["profile", "paper", "twin (median of the rigs)", "5-95 % band",
                           "ratio"], toe)  # fmt: skip
    moved = []
    by3 = {(c.table, c.metric, c.method, c.config): c for c in c3}
    for c in c4:
        o = by3.get((c.table, c.metric, c.method, c.config))
        if o is None or o.within_x2 is None or c.within_x2 is None or o.within_x2 == c.within_x2:
            continue
        moved.append([c.table, c.metric.upper(), f"method {c.method}", c.config,
                      f"{o.ratio:.2f}", f"{c.ratio:.2f}"])  # fmt: skip
    into = sum(1 for r in moved if 0.5 <= float(r[-1]) <= 2)
    lines += ["", f"The cells that crossed the x2 line: {into} into it, {len(moved) - into} out "
              "of it:", ""]  # fmt: skip
    if moved:
        lines += record.table(["table", "metric", "method", "configuration", "ratio v3",
                               "ratio v4"], moved)  # fmt: skip
    else:
        lines += ["none."]
    a, b = json.loads((args.v3 / "rigs.json").read_text()), s4
    dynamic = [(t, k) for t in a["trackers"] for k in a["trackers"][t] if k.startswith("dynamic/")]
    same = sum(a["trackers"][t][k]["values"] == b["trackers"][t][k]["values"] for t, k in dynamic)
    lines += ["", f"The dynamic test's cells (MuJoCo's frames in both): {same} of {len(dynamic)} "
              "the same on every rig."]  # fmt: skip
    print("\n".join(lines))
    if args.docs:
        record.write(
            "pbr_rigs",
            "python benchmarks/pbr_rigs.py V3 V4 --docs (twin bench --scenario "
            f"paper-rig-matcher-v3 / -v4 --rigs {n})",
            lines,
        )


if __name__ == "__main__":
    sys.exit(main())
