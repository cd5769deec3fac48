"""A study's report (``twin sweep``): each metric and the detection rate against
each factor with their 95 % CIs, heat maps for pairs of factors (a full
design), a map of where in the work volume each tracker loses the tool (from
the units' frames), and the pre-selection: the trackers that meet the study's
constraints in every unit, ranked.  From the tidy table; mm, degrees and %.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from twin.output import write_text
from twin.report.figures import save_figure, subplots
from twin.study import Study

#: What the report plots per factor, each with its 95 % interval: (metric, label,
#: scale to the shown unit). A metric no unit has is left out.
PLOTTED = (
    ("tre", "TRE, mm", 1e3),
    ("toe", "TOE, deg", 180.0 / np.pi),
    ("tjm", "TJM, mm", 1e3),
    ("static_detection", "static detection, %", 100.0),
    ("thd_h", "THD_H, mm", 1e3),
    ("dynamic_detection", "dynamic detection, %", 100.0),
)


def _base(study: Study) -> dict:
    return {f.key: f.levels[0] for f in study.factors if f.levels}


def _slice(rows: Sequence[dict], study: Study, key: str) -> list[dict]:
    """The rows whose other factors sit at their first level (a one-at-a-time slice;
    in a full design, the same slice through the grid)."""
    base = {k: v for k, v in _base(study).items() if k != key}
    return [r for r in rows if all(r.get(k) == v for k, v in base.items())]


def _series(rows: Sequence[dict], key: str, tracker: str, metric: str, levels=()):
    """A tracker's metric at each level of ``key``: numbers in ascending order, names
    (a camera, a tool) in the order the study lists them."""
    picked = [r for r in rows if r["tracker"] == tracker and r["metric"] == metric]
    named = levels and all(isinstance(v, str) for v in levels)
    picked.sort(key=lambda r: list(levels).index(r[key]) if named else r[key])
    x = [r[key] for r in picked]
    y = np.array([r["value"] for r in picked], float)
    lo = np.array([r.get("ci_low", np.nan) for r in picked], float)
    hi = np.array([r.get("ci_high", np.nan) for r in picked], float)
    return x, y, lo, hi


def factor_figure(rows: Sequence[dict], study: Study, key: str, path: Path) -> Path:
    """Each plotted metric against the factor ``key``, a line per tracker, each value
    with its 95 % interval as a bar (THD's is where a re-run would fall, so the value
    need not sit inside it)."""
    trackers = list(dict.fromkeys(r["tracker"] for r in rows))
    shown = [m for m in PLOTTED if any(r["metric"] == m[0] and np.isfinite(r["value"])
                                       for r in rows)]  # fmt: skip
    cols = min(3, len(shown)) or 1
    rows_of_panels = -(-len(shown) // cols) or 1
    fig, axes = subplots(rows_of_panels, cols, figsize=(4.6 * cols, 3.2 * rows_of_panels),
                         squeeze=False)  # fmt: skip
    panels = list(axes.ravel())
    levels = next((f.levels for f in study.factors if f.key == key), ())
    for ax, (metric, label, scale) in zip(panels, shown, strict=False):
        for i, t in enumerate(trackers):
            x, y, lo, hi = _series(rows, key, t, metric, levels)
            if not len(x):
                continue
            at = np.arange(len(x)) + (i - (len(trackers) - 1) / 2) * 0.06  # side by side
            line = ax.plot(at, y * scale, marker="o", label=t)[0]
            ax.vlines(at, lo * scale, hi * scale, color=line.get_color(), lw=1.5)
            _ticks(ax.set_xticks, [_level(v) for v in x])
        ax.set_xlabel(key)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for ax in panels[len(shown) :]:
        ax.set_visible(False)
    panels[0].legend(fontsize=7)
    return save_figure(fig, path, path.parent.parent)  # in the study's figures/


def _ticks(set_ticks, labels: list[str], most: int = 9, rotate: bool = False) -> None:
    """A tick at every level, labelled at no more than ``most`` of them (a factor of
    25 levels labels every third), turned when asked (long names)."""
    every = -(-len(labels) // most)
    shown = [t if i % every == 0 else "" for i, t in enumerate(labels)]
    set_ticks(range(len(labels)), shown, rotation=30 if rotate or every > 1 else 0,
              ha="right" if rotate or every > 1 else "center")  # fmt: skip


def heat_map(rows: Sequence[dict], study: Study, a: str, b: str, path: Path) -> Path:
    """TRE over the grid of factors ``a`` x ``b`` (the others at their first level), a
    panel per tracker."""
    others = {k: v for k, v in _base(study).items() if k not in (a, b)}
    picked = [r for r in rows if r["metric"] == "tre"
              and all(r.get(k) == v for k, v in others.items())]  # fmt: skip
    trackers = list(dict.fromkeys(r["tracker"] for r in picked))
    la = next(f.levels for f in study.factors if f.key == a)
    lb = next(f.levels for f in study.factors if f.key == b)
    size = (max(3.6, 1.8 + 0.45 * len(la)), max(3.2, 1.6 + 0.2 * len(lb)))
    fig, axes = subplots(1, len(trackers), figsize=(size[0] * len(trackers), size[1]),
                         squeeze=False)  # fmt: skip
    for ax, t in zip(axes[0], trackers, strict=True):
        grid = np.full((len(lb), len(la)), np.nan)
        for r in picked:
            if r["tracker"] == t:
                grid[lb.index(r[b]), la.index(r[a])] = r["value"] * 1e3
        im = ax.imshow(grid, origin="lower", cmap="viridis", aspect="auto")
        _ticks(ax.set_xticks, [_level(v) for v in la], rotate=any(len(_level(v)) > 4 for v in la))
        _ticks(ax.set_yticks, [_level(v) for v in lb], most=16)
        ax.set_xlabel(a)
        ax.set_ylabel(b)
        ax.set_title(f"{t}: TRE, mm", fontsize=9)
        fig.colorbar(im, ax=ax, shrink=0.8)
    return save_figure(fig, path, path.parent.parent)  # in the study's figures/


def tip_detections(unit_folders: Sequence[Path]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Every frame of every unit with a GT, per tracker: the true tooltip (N, 3) in its
    stream's lens frame (m) and whether the tracker found the tool (N,)."""
    from twin.run_folder import read_frames

    tips: dict[str, list] = {}
    for folder in unit_folders:
        cols = read_frames(Path(folder))
        tip = np.column_stack([cols[f"gt_tip_{a}"] for a in "xyz"])
        has_gt = np.isfinite(tip).all(axis=1)
        for t in dict.fromkeys(cols["tracker"]):
            mine = has_gt & (cols["tracker"] == t)
            tips.setdefault(t, []).append((tip[mine], cols["detected"][mine] == 1))
    return {t: (np.vstack([p for p, _ in v]), np.concatenate([d for _, d in v]))
            for t, v in tips.items()}  # fmt: skip


#: The loss map's cells (m): 10 mm, or a twentieth of a longer span (the distances
#: of a study that moves the camera back).
CELL = 0.01
CELLS = 20


def _edges(v: np.ndarray) -> np.ndarray:
    """Cell edges (mm) along one axis of positions ``v`` (m), a cell beyond each end."""
    cell = max(CELL, (v.max() - v.min()) / CELLS)
    return np.arange(np.floor(v.min() / cell) - 1, np.ceil(v.max() / cell) + 2) * cell * 1e3


def _rate_grid(a: np.ndarray, b: np.ndarray, found: np.ndarray):
    """Cell edges along ``a`` and ``b`` (mm) and the detection rate per cell (NaN: no frame)."""
    edges = [_edges(a), _edges(b)]
    count, *_ = np.histogram2d(a * 1e3, b * 1e3, bins=edges)
    hits, *_ = np.histogram2d(a * 1e3, b * 1e3, bins=edges, weights=found.astype(float))
    with np.errstate(invalid="ignore", divide="ignore"):
        return edges, np.where(count > 0, hits / count, np.nan)


def loss_map(tips: dict[str, tuple[np.ndarray, np.ndarray]], path: Path) -> Path:
    """Where in the work volume each tracker loses the tool: its detection rate in
    cells (``CELL``, ``CELLS``) of the true tooltip's position over every frame of
    the study, facing the camera (x, y) and from above (x, z), mm in its stream's
    lens frame."""
    trackers = list(tips)
    fig, axes = subplots(len(trackers), 2, figsize=(9, 3.1 * len(trackers)), squeeze=False)
    for row, t in zip(axes, trackers, strict=True):
        p, found = tips[t]
        for ax, j in zip(row, (1, 2), strict=True):
            (ex, ey), rate = _rate_grid(p[:, 0], p[:, j], found)
            mesh = ax.pcolormesh(ex, ey, rate.T, cmap="RdYlGn", vmin=0, vmax=1)
            ax.set_xlabel("x, mm")
            ax.set_ylabel(f"{'xyz'[j]}, mm")
            if j == 1:
                ax.invert_yaxis()  # y down: as the camera sees it
                ax.set_aspect("equal")  # z spans the distances: from above, not to scale
        lost = int((~found).sum())
        row[0].set_title(f"{t}: lost {lost} of {len(found)} frames (facing the camera)",
                         fontsize=9)  # fmt: skip
        row[1].set_title("from above (z: away from the camera)", fontsize=9)
        fig.colorbar(mesh, ax=row[1], shrink=0.8, label="detection rate")
    return save_figure(fig, path, path.parent.parent)  # in the study's figures/


def _loss_lines(tips: dict[str, tuple[np.ndarray, np.ndarray]]) -> list[str]:
    """Per tracker: its frames lost, and the distance band (z) where it lost most."""
    lines = []
    for t, (p, found) in tips.items():
        z = p[:, 2] * 1e3
        text = f"- {t}: lost {int((~found).sum())} of {len(found)} frames"
        if (~found).any():
            edges = np.linspace(z.min(), z.max() + 1e-9, 6)
            band = np.digitize(z, edges) - 1
            rates = [found[band == b].mean() if (band == b).any() else np.nan for b in range(5)]
            worst = int(np.nanargmin(rates))
            text += (f"; worst at z = {edges[worst]:.0f}-{edges[worst + 1]:.0f} mm "
                     f"({rates[worst] * 100:.0f} % detected)")  # fmt: skip
        lines.append(text)
    return lines


def _level(v: object) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def _meets(tre: float, detection: float, study: Study) -> bool:
    sel = study.selection
    return bool(np.isfinite(tre) and tre <= sel.tre_max and detection >= sel.detection_min)


def preselection(rows: Sequence[dict], study: Study) -> list[dict]:
    """Every tracker's worst TRE and detection over the units, whether it meets the
    constraints in every unit, and the first unit (by index) where it does not;
    the selected first, then by worst TRE."""
    out = []
    for t in dict.fromkeys(r["tracker"] for r in rows):
        mine = [r for r in rows if r["tracker"] == t]
        tre = {r["unit"]: r["value"] for r in mine if r["metric"] == "tre"}
        det = {r["unit"]: r["value"] for r in mine if r["metric"] == "static_detection"}
        failing = sorted(u for u in det if not _meets(tre.get(u, np.nan), det[u], study))
        worst_tre = max((v for v in tre.values() if np.isfinite(v)), default=np.nan)
        out.append({"tracker": t, "selected": not failing, "worst_tre": worst_tre,
                    "worst_detection": min(det.values(), default=np.nan),
                    "first_failure": failing[0] if failing else None})  # fmt: skip
    return sorted(out, key=lambda d: (not d["selected"], np.nan_to_num(d["worst_tre"], nan=1e9)))


def _factor_lines(rows: Sequence[dict], study: Study, key: str) -> list[str]:
    """Per tracker: TRE and detection at each of the factor's levels."""
    f = next(f for f in study.factors if f.key == key)
    if len(f.levels) < 2:
        return []
    value = {(r["tracker"], r["metric"], r[key]): r["value"] for r in rows}

    def cells(tracker: str, metric: str, scale: float, digits: int) -> str:
        got = (value.get((tracker, metric, level), np.nan) for level in f.levels)
        return " / ".join(f"{v * scale:.{digits}f}" if np.isfinite(v) else "-" for v in got)

    lines = [f"At {key} = {' / '.join(_level(v) for v in f.levels)}:", ""]
    for t in dict.fromkeys(r["tracker"] for r in rows):
        lines.append(f"- {t}: TRE {cells(t, 'tre', 1e3, 2)} mm; detection "
                     f"{cells(t, 'static_detection', 100.0, 0)} %")  # fmt: skip
    return lines


def write_study_report(
    out: Path, study: Study, rows: Sequence[dict], unit_folders: Sequence[Path] = ()
) -> tuple[Path, Path]:
    """``study.md``, ``study.html`` and ``figures/`` in the study's folder ``out``;
    ``unit_folders``' frames give the map of where each tracker lost the tool."""
    from twin.report.document import html_page

    figures = out / "figures"
    figures.mkdir(exist_ok=True)
    units = len({r["unit"] for r in rows})
    lines = [f"# Study {study.id}", "", study.description, "",
             f"{units} units, design `{study.design}`; the tidy table is study.csv "
             "(and study.parquet): a row per unit, tracker and metric, with its 95 % CI "
             "(Student t over the frames; Wilson for a detection rate; for THD, where a "
             "re-run with the unit's noise would fall) and the factors.",
             ""]  # fmt: skip
    if study.design in ("oat", "full"):
        lines += ["## Each factor", "",
                  "One factor at its levels, the others at their first level.", ""]  # fmt: skip
        for f in study.factors:
            name = f.key.replace(".", "_")
            factor_figure(_slice(rows, study, f.key), study, f.key, figures / f"{name}.png")
            lines += [f"### {f.key}", "", *_factor_lines(_slice(rows, study, f.key), study, f.key),
                      "", f"![{f.key}](figures/{name}.png)", ""]  # fmt: skip
    if study.design == "full" and len(study.factors) >= 2:
        lines += ["## Pairs of factors", ""]
        for fa, fb in itertools.combinations(study.factors, 2):
            name = f"{fa.key}__{fb.key}".replace(".", "_")
            heat_map(rows, study, fa.key, fb.key, figures / f"{name}.png")
            lines += [f"![{fa.key} x {fb.key}](figures/{name}.png)", ""]
    tips = tip_detections(unit_folders) if unit_folders else {}
    if tips:
        loss_map(tips, figures / "work_volume.png")
        lines += ["## Where each tracker loses the tool", "",
                  "Every frame of every unit (static and dynamic), by where the true "
                  "tooltip was: the detection rate per cell, in each tracker's stream lens "
                  "frame (z is the distance from the camera).", "", *_loss_lines(tips), "",
                  "![work volume](figures/work_volume.png)", ""]  # fmt: skip
    sel = study.selection
    header = "| rank | tracker | selected | worst TRE mm | worst detection % | first failing unit |"
    lines += ["## Pre-selection", "",
              f"Constraints: TRE <= {sel.tre_max * 1e3:g} mm and static detection >= "
              f"{sel.detection_min * 100:g} % in every unit.", "",
              header, "|---|---|---|---|---|---|"]  # fmt: skip
    for i, d in enumerate(preselection(rows, study), 1):
        fail = "" if d["first_failure"] is None else f"unit-{d['first_failure']:04d}"
        chosen = "yes" if d["selected"] else "no"
        lines.append(f"| {i} | {d['tracker']} | {chosen} | {d['worst_tre'] * 1e3:.2f} | "
                     f"{d['worst_detection'] * 100:.1f} | {fail} |")  # fmt: skip
    md = "\n".join(lines) + "\n"
    write_text(out / "study.md", md, out)
    write_text(out / "study.html", html_page(md, out), out)
    return out / "study.md", out / "study.html"
