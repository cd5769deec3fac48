"""The twin beside real cameras (docs/real-cameras.md): every published measurement
of ``benchmarks/real/`` (or the reference files given), the twin set to its
conditions (camera, depth mode, a flat wall at its distance, the region and the
frames it sampled) on each rig of a realistic profile, and the real number beside
the twin's and their ratio. Nothing here fits the twin: the numbers are compared,
never used to set a magnitude.

``MUJOCO_GL=egl python benchmarks/real_cameras.py [FILES...] [--rigs 5]
[--scenario paper-rig-matcher-v3,paper-rig-matcher-v5,paper-rig-v3] [--docs]``
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import record  # noqa: E402  (this folder's: the machine line)

from twin.bench.real_references import QUANTITIES, Prediction, predict, read_references
from twin.bench_scenario import read_bench
from twin.errors import TwinError

REAL = Path(__file__).parent / "real"
FIGURE = Path(__file__).parents[1] / "docs" / "images" / "real-cameras.png"


def compare(paths: list[Path], scenario_name: str, rigs: int, seed: int) -> list[tuple]:
    """(reference, prediction) for every row of every file."""
    scenario = read_bench(scenario_name)
    first = scenario.realism.rig_seed
    seeds = range(first, first + rigs) if scenario.realism.enabled else range(first, first + 1)
    out = []
    for ref in read_references(paths):
        for row in ref.rows:
            out.append((ref, predict(ref, row, scenario, seeds, seed)))
    return out


def _twin(p: Prediction) -> str:
    """The twin's value and, in brackets, its rigs' range."""
    if not p.modelled:
        return "0 (no model)"
    lo, hi = min(p.values), max(p.values)
    if p.row.quantity == "depth_bias":
        return f"±{p.twin:.3g} [{lo:+.3g}, {hi:+.3g}]"
    return f"{p.twin:.3g} [{lo:.3g}, {hi:.3g}]"


def _label(ref_id: str) -> str:
    """A source's short name: its id up to its year or number (fraze-2026)."""
    parts = ref_id.split("-")
    n = next((i for i, x in enumerate(parts) if x.isdigit()), len(parts) - 1)
    return "-".join(parts[: n + 1])


def table(results: list[tuple], scenario: str, rigs: int) -> list[str]:
    """One profile's rows: the real value beside the twin's (the median over its
    rigs, the RMS for a bias, their range in brackets) and the ratio real / twin."""
    body = []
    for ref, p in results:
        ratio = "-" if p.ratio is None else f"{p.ratio:.2f}"
        body.append([_label(ref.id), p.row.quantity, f"{p.row.distance_m:g}", p.row.frames,
                     f"{p.row.value:g}", _twin(p),
                     f"**{ratio}**" if p.within_2x else ratio])  # fmt: skip
    lines = [
        f"`{scenario}` on {rigs} rigs, values in mm: the twin's median over its rigs (the "
        "RMS for a bias) and their range in brackets; ratio = real / twin (|real| / the "
        "RMS for a bias), in bold within x2:",
        "",
    ]
    header = ["source", "quantity", "Z m", "frames", "real", "twin [rigs]", "ratio"]
    return lines + record.table(header, body)


def summary(by_profile: dict[str, list[tuple]]) -> list[str]:
    """Per quantity and profile: the rows within x2 and the ratios' median and range."""
    names = list(by_profile)
    lines = ["| quantity | rows | " + " | ".join(f"`{n}`: within x2, ratio" for n in names) + " |"]
    lines.append("|---|---|" + "---|" * len(names))
    first = by_profile[names[0]]
    for q in QUANTITIES:
        n_rows = sum(p.row.quantity == q for _, p in first)
        if not n_rows:
            continue
        cells = []
        for n in names:
            ps = [p for _, p in by_profile[n] if p.row.quantity == q]
            rs = [p.ratio for p in ps if p.ratio is not None]
            spread = f"{np.median(rs):.2f} ({min(rs):.2f} to {max(rs):.2f})" if rs else "no model"
            cells.append(f"{sum(p.within_2x for p in ps)}, {spread}")
        lines.append(f"| {q} | {n_rows} | " + " | ".join(cells) + " |")
    modelled = sum(p.modelled for _, p in first)
    counts = [sum(p.within_2x for _, p in by_profile[n]) for n in names]
    lines.append(f"| all | {len(first)} ({modelled} modelled) | "
                 + " | ".join(f"{c} within x2" for c in counts) + " |")  # fmt: skip
    return lines


#: Line styles of the profiles' medians, in their order.
STYLES = ("-", "--", ":", "-.")


def figure(by_profile: dict[str, list[tuple]], path: Path) -> None:
    """Three panels against distance: the region's SD, the plane-fit RMS, the bias;
    the real units as points, each profile's rigs as a band and their median."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [("region_sd", "SD over frames of a region's mean depth (mm)", True),
              ("plane_sd", "plane-fit RMS, one frame (mm)", True),
              ("depth_bias", "mean depth less the true distance (mm)", False)]  # fmt: skip
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 12))
    first = next(iter(by_profile.values()))
    for ax, (q, label, log) in zip(axes, panels, strict=True):
        for ref in dict.fromkeys(r.id for r, p in first if p.row.quantity == q):
            for k, (name, results) in enumerate(by_profile.items()):
                ps = sorted((p for r, p in results if r.id == ref and p.row.quantity == q
                             and p.row.frames <= 100), key=lambda p: p.row.distance_m)  # fmt: skip
                z = [p.row.distance_m for p in ps]
                v = np.array([p.values for p in ps])
                ax.fill_between(z, v.min(axis=1), v.max(axis=1), alpha=0.2, color=f"C{k}")
                # profiles that agree would hide one another: each its own dashes
                ax.plot(z, np.median(v, axis=1), STYLES[k % len(STYLES)], color=f"C{k}",
                        lw=1.5, label=f"twin {name}: median, band of its rigs")  # fmt: skip
            ax.plot(z, [p.row.value for p in ps], "ko", label=f"real: {ref}")
        ax.set_xlabel("distance to the wall (m)")
        ax.set_ylabel(label)
        if log:
            ax.set_yscale("log")
        else:
            ax.axhline(0, color="k", lw=0.5)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("The twin's D435i beside published real units (a flat wall facing the camera)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("files", type=Path, nargs="*", help=f"reference files (default: {REAL})")
    ap.add_argument(
        "--scenario",
        default="paper-rig-matcher-v3,paper-rig-matcher-v5,paper-rig-v3",
        help="realistic profiles, bench ids (comma list; each drawn in the figure)",
    )
    ap.add_argument("--rigs", type=int, default=5, help="rigs from each profile's rig_seed on")
    ap.add_argument("--seed", type=int, default=0, help="seed of the frames' noise")
    ap.add_argument(
        "--docs",
        action="store_true",
        help="write benchmarks/results/real_cameras.md and docs/images/real-cameras.png",
    )
    args = ap.parse_args()
    if not 1 <= args.rigs <= 50:
        ap.error(f"--rigs {args.rigs}: expected 1 to 50")
    names = [s.strip() for s in args.scenario.split(",") if s.strip()]
    if not names:
        ap.error(f"--scenario {args.scenario!r}: expected bench ids separated by commas")
    try:
        by_profile = {n: compare(args.files or [REAL], n, args.rigs, args.seed) for n in names}
    except (TwinError, ValueError) as e:
        print(f"real_cameras.py: {e}", file=sys.stderr)
        return 2
    lines = summary(by_profile)
    for n, results in by_profile.items():
        lines += ["", *table(results, n, args.rigs)]
    print("\n".join(lines))
    if args.docs:
        figure(by_profile, FIGURE)
        cmd = (f"MUJOCO_GL=egl python benchmarks/real_cameras.py --scenario {','.join(names)} "
               f"--rigs {args.rigs} --docs")  # fmt: skip
        record.write("real_cameras", cmd, lines)
    return 0


if __name__ == "__main__":
    sys.exit(main())
