"""A selection task's report (``twin select``): every candidate's measures with
their 5-95 % band over the rig instances, each requirement met or not, the
ranking, a Pareto figure of accuracy against coverage, a detection map over the
working volume per candidate, and the verdict with the reason each rejected
candidate is rejected.  From the units' measures; mm, degrees, % and ms.

A requirement is met when the candidate meets it on the band's worse end (the
95th percentile over rigs of an error, the 5th of a detection rate): with one
rig, its one value; so a selected candidate meets it on 19 rigs of 20.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from twin.output import write_text
from twin.report.figures import save_figure, subplots
from twin.task import REQUIREMENTS, Task

#: Each requirement: its label, the scale to the shown unit, the unit, and whether
#: less is better.
SHOWN = {
    "tre": ("TRE", 1e3, "mm", True),
    "toe": ("TOE", 180.0 / np.pi, "deg", True),
    "tjm": ("TJM", 1e3, "mm", True),
    "detection": ("detection", 100.0, "%", False),
    "latency": ("latency", 1e3, "ms", True),
}


def summarise(task: Task, measures: Sequence[dict]) -> list[dict]:
    """A row per candidate: each measure's median and 5-95 % band over its rigs,
    whether each asked requirement is met, the reasons of those that are not, and
    whether it is selected; ranked (selected first, then fewer failures, then TRE)."""
    out = []
    for label in dict.fromkeys(m["candidate"] for m in measures):
        mine = [m for m in measures if m["candidate"] == label]
        row = {k: mine[0][k] for k in ("candidate", "camera", "tool", "tracker")}
        row["rigs"] = len(mine)
        reasons = []
        for key in (*REQUIREMENTS, "dynamic_detection"):
            v = np.array([m[key] for m in mine], float)
            finite = v[np.isfinite(v)]
            med = float(np.median(finite)) if len(finite) == len(v) else np.nan
            lo, hi = np.percentile(finite, [5, 95]) if len(finite) == len(v) else (np.nan,) * 2
            row[key], row[f"{key}_lo"], row[f"{key}_hi"] = med, float(lo), float(hi)
            bound = getattr(task.requirements, key, None)
            if bound is None:
                continue
            label_, scale, unit, less = SHOWN[key]
            worse = float(hi) if less else float(lo)
            met = bool(np.isfinite(worse) and (worse <= bound if less else worse >= bound))
            row[f"{key}_met"] = met
            if not met:
                shown = "not measured" if not np.isfinite(worse) else f"{worse * scale:.3g} {unit}"
                sign = ">" if less else "<"
                where = "" if len(mine) == 1 else (" at the rigs' 95th percentile" if less
                                                   else " at the rigs' 5th percentile")  # fmt: skip
                reasons.append(f"{label_} {shown}{where} {sign} {bound * scale:.3g} {unit}"
                               if np.isfinite(worse) else f"{label_} not measured")  # fmt: skip
        row["failures"] = len(reasons)
        row["reasons"] = reasons
        row["selected"] = not reasons
        out.append(row)
    return sorted(out, key=lambda r: (not r["selected"], r["failures"],
                                      np.nan_to_num(r["tre"], nan=1e9)))  # fmt: skip


def pareto_front(rows: Sequence[dict]) -> list[str]:
    """The candidates no other beats on both accuracy (TRE) and coverage (detection)."""
    ok = [r for r in rows if np.isfinite(r["tre"]) and np.isfinite(r["detection"])]
    front = []
    for r in ok:
        beaten = any(
            o["tre"] <= r["tre"]
            and o["detection"] >= r["detection"]
            and (o["tre"] < r["tre"] or o["detection"] > r["detection"])
            for o in ok
        )
        if not beaten:
            front.append(r["candidate"])
    return front


def pareto_figure(task: Task, rows: Sequence[dict], path: Path) -> Path:
    """TRE at the task's percentile against the detection over the volume, a point per
    candidate (median over rigs, the band as bars), the front joined and labelled,
    the requirements as lines."""
    fig, ax = subplots(1, 1, figsize=(9.0, 6.0))
    front = set(pareto_front(rows))
    cameras = list(dict.fromkeys(r["camera"] for r in rows))
    markers = "osD^v<>P*X"
    colours = {t: f"C{i % 10}" for i, t in enumerate(dict.fromkeys(r["tracker"] for r in rows))}
    for r in rows:
        if not (np.isfinite(r["tre"]) and np.isfinite(r["detection"])):
            continue
        x, y = r["detection"] * 100, r["tre"] * 1e3
        xerr = [[x - r["detection_lo"] * 100], [r["detection_hi"] * 100 - x]]
        yerr = [[y - r["tre_lo"] * 1e3], [r["tre_hi"] * 1e3 - y]]
        ax.errorbar(x, y, xerr=xerr, yerr=yerr, fmt=markers[cameras.index(r["camera"]) % 10],
                    color=colours[r["tracker"]], ms=8 if r["candidate"] in front else 5,
                    mec="k" if r["candidate"] in front else "none", elinewidth=0.8,
                    alpha=1.0 if r["candidate"] in front else 0.6)  # fmt: skip
        if r["candidate"] in front:
            ax.annotate(r["candidate"], (x, y), textcoords="offset points", xytext=(6, 4),
                        fontsize=7)  # fmt: skip
    pts = sorted((r["detection"] * 100, r["tre"] * 1e3) for r in rows if r["candidate"] in front)
    if pts:
        ax.plot(*zip(*pts, strict=True), color="k", lw=0.8, ls=":")
    req = task.requirements
    if req.tre is not None:
        ax.axhline(req.tre * 1e3, color="r", lw=0.8, ls="--")
    if req.detection is not None:
        ax.axvline(req.detection * 100, color="r", lw=0.8, ls="--")
    ax.set_yscale("log")
    ax.set_xlabel("static detection over the volume, %")
    ax.set_ylabel(f"TRE at the {req.percentile:g}th percentile, mm")
    ax.set_title("Accuracy against coverage (front joined; red: the requirements)")
    for i, cam in enumerate(cameras):
        ax.plot([], [], markers[i % 10], color="grey", label=cam)
    for t, col in colours.items():
        ax.plot([], [], "s", color=col, label=t)
    ax.legend(fontsize=7, loc="best", ncols=2)
    return save_figure(fig, path, path.parent.parent)


def detection_map(rows: Sequence[dict], measures: Sequence[dict], path: Path) -> Path:
    """A panel per candidate (in rank order): each static pose's true tooltip seen
    from above (x across the image, z the distance from the lens, in the tracker's
    lens frame), coloured by the share of its frames detected (over the rigs)."""
    n = len(rows)
    cols = min(6, n)
    nrows = int(np.ceil(n / cols))
    fig, axes = subplots(nrows, cols, figsize=(2.4 * cols, 2.3 * nrows), squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    for ax, r in zip(axes.ravel(), rows, strict=False):
        poses: dict[str, list] = {}
        for m in measures:
            if m["candidate"] == r["candidate"]:
                for name, (tip, rate) in m["poses"].items():
                    poses.setdefault(name, []).append((tip, rate))
        tips = np.array([np.nanmean([t for t, _ in v], axis=0) for v in poses.values()])
        rates = np.array([np.mean([x for _, x in v]) for v in poses.values()])
        ax.scatter(tips[:, 0] * 1e3, tips[:, 2] * 1e3, c=rates * 100, vmin=0, vmax=100,
                   cmap="RdYlGn", s=28, edgecolors="k", linewidths=0.3)  # fmt: skip
        ax.set_title(f"{r['candidate']}: {np.mean(rates):.0%}", fontsize=6.5)
        ax.tick_params(labelsize=6)
    fig.suptitle("Detection over the working volume, pose by pose (green: every frame, red: "
                 "none): x across and z away from the lens, mm", fontsize=9)  # fmt: skip
    return save_figure(fig, path, path.parent.parent)


def _cell(row: dict, key: str) -> str:
    label, scale, unit, _ = SHOWN.get(key, (key, 100.0, "%", False))
    v, lo, hi = row[key], row[f"{key}_lo"], row[f"{key}_hi"]
    if not np.isfinite(v):
        return "-"
    digits = 1 if unit in ("%", "ms") else 2
    text = f"{v * scale:.{digits}f}"
    if row["rigs"] > 1:
        text += f" ({lo * scale:.{digits}f}-{hi * scale:.{digits}f})"
    met = row.get(f"{key}_met")
    return text + ("" if met is None else " ✓" if met else " ✗")


def write_select_report(
    out: Path,
    task: Task,
    rows: Sequence[dict],
    measures: Sequence[dict],
    rejected: Sequence,
    wall_s: float,
    ran: str,
) -> tuple[Path, Path]:
    """``select.md``, ``select.html`` and ``figures/`` in the task's folder ``out``;
    ``ran`` says what ran where, ``wall_s`` how long the command took."""
    from twin.report.document import html_page

    figures = out / "figures"
    figures.mkdir(exist_ok=True)
    pareto_figure(task, rows, figures / "pareto.png")
    detection_map(rows, measures, figures / "detection_map.png")
    req = task.requirements
    asked = [k for k in REQUIREMENTS if getattr(req, k) is not None]
    bounds = "; ".join(
        f"{SHOWN[k][0]} {'<=' if SHOWN[k][3] else '>='} {getattr(req, k) * SHOWN[k][1]:.3g} "
        f"{SHOWN[k][2]}"
        for k in asked
    )
    selected = [r for r in rows if r["selected"]]
    v = task.volume
    volume = (f"a {' x '.join(map(str, v.grid))} grid over the arm's envelope ({v.margin:.0%} "
              "of each joint's range left out at both ends)" if v.kind == "envelope" else
              f"a {' x '.join(map(str, v.grid))} grid of tooltip positions from "
              f"{list(v.lo)} to {list(v.hi)} m in each camera's own lens frame")  # fmt: skip
    lines = [f"# Selection {task.id}", "", task.description, "",
             f"Profile `{task.profile}`"
             + (f", {task.rigs} rig instances" if task.rigs > 1 else "")
             + f"; the working volume is {volume}; {task.protocol.frames} frames per pose"
             + (f" and a {task.protocol.duration:g} s loop" if task.protocol.duration else "")
             + f". {len(rows)} candidates: {ran} in {wall_s:.0f} s.", "",
             f"Requirements: {bounds}; TRE and TOE at the {req.percentile:g}th percentile of "
             "each unit's static frames, detection over every static frame of the volume, "
             "latency the tracker's median time per frame plus its lag behind the truth on "
             "the loop. A requirement is met on the worse end of the 5-95 % band over the "
             "rigs (the bracket).", "",
             "## Verdict", ""]  # fmt: skip
    if selected:
        lines.append(f"{len(selected)} of {len(rows)} candidates meet every requirement; "
                     f"the best is **{selected[0]['candidate']}**:")  # fmt: skip
        lines += [""] + [f"- {r['candidate']}" for r in selected] + [""]
    else:
        lines += [f"No candidate meets every requirement. The nearest is "
                  f"**{rows[0]['candidate']}** ({'; '.join(rows[0]['reasons'])}).", ""]  # fmt: skip
    lines += ["Rejected, and why:", ""]
    lines += [f"- {r['candidate']}: {'; '.join(r['reasons'])}" for r in rows if not r["selected"]]
    if rejected:
        lines += ["", "Not candidates (the combination cannot run):", ""]
        lines += [f"- {r.candidate.label}: {r.why}" for r in rejected]
    head = ["rank", "candidate", *[f"{SHOWN[k][0]} {SHOWN[k][2]}" for k in REQUIREMENTS],
            "dynamic detection %", "selected"]  # fmt: skip
    lines += ["", "## Ranking", "", "Median over rigs (5-95 % band); ✓ met, ✗ not.", "",
              "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]  # fmt: skip
    for i, r in enumerate(rows, 1):
        cells = [_cell(r, k) for k in (*REQUIREMENTS, "dynamic_detection")]
        lines.append(f"| {i} | {r['candidate']} | " + " | ".join(cells)
                     + f" | {'yes' if r['selected'] else 'no'} |")  # fmt: skip
    front = pareto_front(rows)
    lines += ["", "## Accuracy against coverage", "",
              f"The Pareto front (no candidate more accurate and seeing more): "
              f"{', '.join(front) or 'none'}.", "", "![Pareto](figures/pareto.png)", "",
              "## Detection over the working volume", "",
              "![detection map](figures/detection_map.png)", "",
              "The units' runs are in `units/` (each a run folder: `twin report` reads it); "
              "`select.csv` (and `.parquet`) has a row per unit, `candidates.csv` a row per "
              "candidate.", ""]  # fmt: skip
    md = "\n".join(lines) + "\n"
    write_text(out / "select.md", md, out)
    write_text(out / "select.html", html_page(md, out), out)
    return out / "select.md", out / "select.html"
