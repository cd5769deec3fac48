"""The report's figures, after the paper's Figs. 9-12: bar charts of the mean
with its 95 % CI and significance stars, tip jitter, and tracked against
programmed trajectories.  matplotlib with the headless Agg backend; mm.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from twin.output import replacing
from twin.results import Results
from twin.units import MM


def subplots(*grid: int, figsize: tuple[float, float], **kwargs):
    """A figure and its axes, drawn without pyplot: the report never switches the
    caller's matplotlib backend (a notebook keeps its inline plots)."""
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(*grid, **kwargs)


#: Bars whose largest mean is more than this many times their smallest are drawn on a
#: log axis, so that one tracker's millimetres do not flatten the others' tenths.
LOG_SPAN = 10.0


def _bars(
    ax, names: list[str], configs: list[str], summaries: dict, title: str, stars: dict
) -> bool:
    """Grouped bars of the mean (mm) with its 95 % CI per configuration; returns whether
    the axis is logarithmic (the means span more than ``LOG_SPAN``)."""
    width = 0.8 / max(len(names), 1)
    x = np.arange(len(configs))
    every = [(summaries[n].get(c) or {}).get("mean") for n in names for c in configs]
    positive = [m for m in every if m is not None and m > 0]
    log = bool(positive) and max(positive) > LOG_SPAN * min(positive)
    for i, n in enumerate(names):
        means, lo, hi = [], [], []
        for c in configs:
            d = summaries[n].get(c) or {}
            m = d.get("mean")
            ci = d.get("ci95") or [None, None]
            means.append(np.nan if m is None else m * MM)
            low = 0 if m is None or ci[0] is None else (m - ci[0]) * MM
            lo.append(min(low, 0.999 * m * MM) if log and m is not None and m > 0 else low)
            hi.append(0 if m is None or ci[1] is None else (ci[1] - m) * MM)
        label = f"{n} {stars.get(n, '')}".strip()
        ax.bar(
            x + (i - (len(names) - 1) / 2) * width,
            means,
            width,
            yerr=[lo, hi],
            capsize=3,
            label=label,
        )
    ax.set_xticks(x, configs)
    if log:
        from matplotlib.ticker import FuncFormatter

        ax.set_yscale("log")  # a CI reaching below zero is cut at the axis' foot
        ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        # label the 2s and 5s between the decades, not every minor tick
        ax.yaxis.set_minor_formatter(
            FuncFormatter(lambda v, _: f"{v:g}" if f"{v:.0e}"[0] in "25" else "")
        )
    ax.set_ylabel("mm (log axis)" if log else "mm")
    ax.set_title(title)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    return log


def write_figures(
    figdir: Path, results: Results, cols: dict[str, np.ndarray], programmed: dict[str, np.ndarray]
) -> list[Path]:
    """Write a run's figures (PNG) into ``figdir`` from its ``results``, its frames
    (``cols``, the columns of frames.csv) and each tracker's ``programmed`` path of the
    dynamic phase (N, 3, m; empty where there is none); returns the paths."""
    figdir = Path(figdir)
    figdir.mkdir(exist_ok=True)
    written = []
    static = results.static()
    if static:
        configs = next(iter(static.values())).names
        names = list(static)
        kstars = {n: s.overall["kruskal_tre"]["stars"] for n, s in static.items()}
        fig, ax = subplots(figsize=(8, 4))
        tre = {
            n: {c: s.configurations.get(c, {}).get("tre", {}).get("norm") for c in configs}
            for n, s in static.items()
        }
        _bars(
            ax,
            names,
            configs,
            tre,
            "TRE at the tooltip: mean and 95 % CI (stars: Kruskal-Wallis)",
            kstars,
        )
        written.append(_save(fig, figdir / "tre.png"))
        fig, axes = subplots(1, 2, figsize=(11, 4))
        for ax, metric in zip(axes, ("fle", "fre"), strict=True):
            measured = [n for n in names if static[n].overall[metric].get("mean") is not None]
            if not measured:
                ax.set_axis_off()
                ax.set_title(f"{metric.upper()}: not measured by these trackers")
                continue
            data = {
                n: {c: static[n].configurations.get(c, {}).get(metric) for c in configs}
                for n in measured
            }
            _bars(ax, measured, configs, data, f"{metric.upper()}: mean and 95 % CI", {})
        written.append(_save(fig, figdir / "fle_fre.png"))
    static_rows = cols["phase"] == "static"
    if static_rows.any():  # every configuration (a row) of every tracker (a column)
        configs = list(dict.fromkeys(cols["config"][static_rows]))
        names = list(dict.fromkeys(cols["tracker"][static_rows]))
        fig, axes = subplots(
            len(configs), len(names), figsize=(3.0 * len(names), 2.2 * len(configs)),
            squeeze=False, sharex=True,
        )  # fmt: skip
        for i, config in enumerate(configs):
            for ax, n in zip(axes[i], names, strict=True):
                m = static_rows & (cols["tracker"] == n) & (cols["config"] == config)
                tips = np.column_stack([cols[f"tip_{a}"][m] for a in "xyz"]) * MM
                for k, a in enumerate("xyz"):
                    if np.isfinite(tips[:, k]).any():
                        ax.plot(tips[:, k] - np.nanmean(tips[:, k]), label=a, lw=0.8)
                if not ax.lines:
                    ax.text(0.5, 0.5, "no detection", ha="center", va="center",
                            transform=ax.transAxes, fontsize=8, color="0.4")  # fmt: skip
                ax.set_title(f"{n}, {config}", fontsize=8)
                ax.tick_params(labelsize=7)
            axes[i][0].set_ylabel("tip - mean, mm", fontsize=7)
        for ax in axes[-1]:
            ax.set_xlabel("frame", fontsize=7)
        drawn = [ax for ax in axes.flat if ax.lines]
        if drawn:  # one legend, on the first panel with lines
            drawn[0].legend(fontsize=6)
        written.append(_save(fig, figdir / "jitter.png"))
    dyn = cols["phase"] == "dynamic"
    if dyn.any():
        # the tracked tooltip against the programmed path, and where in the work volume
        # each tracker lost the tool (its true tip then): facing the camera, and from above
        names = list(dict.fromkeys(cols["tracker"][dyn]))
        fig, axes = subplots(2, len(names), figsize=(3.2 * len(names), 6.0), squeeze=False)
        for k, n in enumerate(names):
            points = programmed.get(n, np.zeros((0, 3)))
            path = points * MM if len(points) else None
            m = dyn & (cols["tracker"] == n)
            lost = m & ~np.isfinite(cols["tip_x"])
            for row, (a, b) in enumerate((("x", "y"), ("x", "z"))):
                ax = axes[row][k]
                i, j = "xyz".index(a), "xyz".index(b)
                if path is not None:
                    ax.plot(path[:, i], path[:, j], "k-", lw=0.8, label="programmed")
                ax.plot(cols[f"tip_{a}"][m] * MM, cols[f"tip_{b}"][m] * MM, ".", ms=2,
                        label="tracked")  # fmt: skip
                if lost.any():
                    ax.plot(cols[f"gt_tip_{a}"][lost] * MM, cols[f"gt_tip_{b}"][lost] * MM, "rx",
                            ms=3, label=f"lost ({int(lost.sum())})")  # fmt: skip
                ax.set_xlabel(f"{a} (mm, lens frame)", fontsize=8)
                ax.set_ylabel(f"{b} (mm)", fontsize=8)
                ax.set_aspect("equal", adjustable="datalim")
                ax.legend(fontsize=6)
            axes[0][k].set_title(n, fontsize=9)
            axes[0][k].invert_yaxis()  # y down in the lens frame: as the camera sees it
        written.append(_save(fig, figdir / "trajectories.png"))
        written.append(_save(_tre_over_time(cols, dyn, names), figdir / "tre_time.png"))
    return written


def _tre_over_time(cols: dict, dyn: np.ndarray, names: list[str]):
    """The dynamic test's TRE at each frame (the tracked tooltip's distance from the
    true one, mm) against the run's time, a panel per tracker; a lost frame marked at
    the axis' foot."""
    grid = (-(-len(names) // 2), min(len(names), 2))  # two panels a row
    fig, axes = subplots(*grid, figsize=(4.6 * grid[1], 1.9 * grid[0] + 0.6), squeeze=False,
                         sharex=True)  # fmt: skip
    for ax in axes.flat[len(names) :]:
        ax.set_axis_off()
    for ax, n in zip(axes.flat, names, strict=False):
        m = dyn & (cols["tracker"] == n)
        t = cols["t"][m] - cols["t"][m].min() if m.any() else cols["t"][m]
        tip = np.column_stack([cols[f"tip_{a}"][m] for a in "xyz"])
        gt = np.column_stack([cols[f"gt_tip_{a}"][m] for a in "xyz"])
        tre = np.linalg.norm(tip - gt, axis=1) * MM
        ax.plot(t, tre, lw=0.8)
        lost = ~np.isfinite(tre)
        if lost.any():
            ax.plot(t[lost], np.zeros(lost.sum()), "rx", ms=3, label=f"lost ({int(lost.sum())})")
            ax.legend(fontsize=6, loc="upper right")
        ax.set_ylim(bottom=0)
        ax.set_ylabel("TRE, mm", fontsize=8)
        ax.set_title(n, fontsize=9)
        ax.tick_params(labelsize=7)
    for ax in axes.flat[max(len(names) - grid[1], 0) : len(names)]:
        ax.set_xlabel("time in the dynamic test, s", fontsize=8)
        ax.tick_params(labelbottom=True)  # the last of its column
    return fig


def _save(fig, path: Path) -> Path:
    return save_figure(fig, path, path.parent.parent)


def save_figure(fig, path: Path, root: Path | None = None) -> Path:
    """``fig`` laid out and written as ``path`` (PNG, 110 dpi), whole or not at all;
    ``root``: the folder it must lie in (a run's, for its ``figures/``)."""
    fig.tight_layout()
    with replacing(path, root) as tmp:
        fig.savefig(tmp, dpi=110)
    return Path(path)
