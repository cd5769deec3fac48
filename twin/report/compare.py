"""``twin compare RUN...``: runs side by side (the twin against the real rig,
tracker settings, rig instances), per tracker and metric, each against the
first, the difference flagged when it is below the GT's U_3D (as evo_res
tabulates trajectories)."""

from __future__ import annotations

from pathlib import Path

from twin.results import Results
from twin.run_folder import RunFolderError, RunInfo, check_recorded, read_frames, read_run
from twin.units import DEG, MM

#: (label, path into a tracker's results, scale, unit)
ROWS = (
    ("TRE", ("static", "overall", "tre", "norm", "mean"), MM, "mm"),
    ("TRE RMS", ("static", "overall", "tre", "norm", "rms"), MM, "mm"),
    ("TOE", ("static", "overall", "toe", "angle", "mean"), DEG, "deg"),
    ("TJM", ("static", "overall", "tjm", "norm", "mean"), MM, "mm"),
    ("FLE", ("static", "overall", "fle", "mean"), MM, "mm"),
    ("FRE", ("static", "overall", "fre", "mean"), MM, "mm"),
    ("static detection", ("static", "overall", "detection_rate"), 100.0, "%"),
    ("THD_S", ("dynamic", "thd_s"), MM, "mm"),
    ("THD_T", ("dynamic", "thd_t"), MM, "mm"),
    ("THD_H", ("dynamic", "thd_h"), MM, "mm"),
    ("dynamic points", ("dynamic", "points"), 1.0, ""),
)


def _checked(run: Path) -> tuple[Results, RunInfo]:
    """A run's results and run.json, refused when they are not its run's: results.json
    of another scenario or seed than run.json's, or a complete run's frames.csv that
    lost rows since (``twin report RUN`` recomputes the results)."""
    results, meta = Results.load(run), read_run(run)
    if (results.scenario, results.seed) != (meta.scenario, meta.seed):
        raise RunFolderError(
            f"{run / 'results.json'} is of {results.scenario} seed {results.seed}, its run.json "
            f"of {meta.scenario} seed {meta.seed}: `twin report {run}` makes it again"
        )
    check_recorded(meta, read_frames(run), run)
    return results, meta


def _row_names(meta: RunInfo) -> dict[str, str]:
    """A run's trackers by the row each stands in: a scored log's in the row of the
    tracker whose ground truth scored it, so that it stands beside that tracker."""
    names = {n: n for n in meta.trackers}
    if meta.score and meta.score.get("tracker_gt"):
        names = {n: meta.score["tracker_gt"] for n in names}
    return names


def compare_data(runs: list[Path]) -> dict:
    """Every run's figures per tracker and metric (SI), each run's difference from the
    first, and whether a length difference exceeds the first run's GT U_3D."""
    checked = [_checked(Path(r)) for r in runs]
    results = [r for r, _ in checked]
    # each run's trackers by row: {row: the tracker's results}
    by_row = [{_row_names(m).get(n, n): t for n, t in r.trackers.items()} for r, m in checked]
    U = results[0].U_3d
    names = list(dict.fromkeys(n for r in by_row for n in r))
    rows = []
    for name in names:
        for label, path, scale, unit in ROWS:
            values = [r[name].value(*path) if name in r else None for r in by_row]
            if all(v is None for v in values):
                continue
            base = values[0]
            diffs = [None if v is None or base is None else v - base for v in values[1:]]
            flags = [None if d is None or unit != "mm" else abs(d) > U for d in diffs]
            rows.append(
                {
                    "tracker": name, "metric": label, "unit": unit, "scale": scale,
                    "values": values, "minus_first": diffs, "distinguishable": flags,
                }
            )  # fmt: skip
    return {
        "runs": [
            {
                "path": str(r),
                "scenario": res.scenario,
                "log_of": (meta.score or {}).get("tracker_gt"),
            }
            for r, (res, meta) in zip(runs, checked, strict=True)
        ],  # fmt: skip
        "U_3d": U,
        "rows": rows,
    }


def render_markdown(data: dict) -> str:
    """The comparison as a Markdown table: a column per run, then each run minus the first."""
    runs = data["runs"]
    label = [
        f"{Path(r['path']).name} (" + (f"log scored as {r['log_of']}" if r.get("log_of")
                                       else r["scenario"]) + ")"
        for r in runs
    ]  # fmt: skip
    head = ["tracker", "metric", *label[:1], *label[1:], *(f"{x} - first" for x in label[1:])]
    lines = [
        f"# {len(runs)} runs against {label[0]}",
        "",
        f"Differences of lengths below the first run's GT U_3D = {data['U_3d'] * MM:.3f} mm "
        "are not distinguishable (marked no).",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for row in data["rows"]:
        s, unit = row["scale"], row["unit"]
        cells = ["n/a" if v is None else f"{v * s:.3f} {unit}".strip() for v in row["values"]]
        for d, flag in zip(row["minus_first"], row["distinguishable"], strict=True):
            text = "" if d is None else f"{round(d * s, 3) + 0.0:+.3f}"  # no -0.000
            cells.append(text + (" (no)" if flag is False else ""))
        lines.append(f"| {row['tracker']} | {row['metric']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plain_json(data: dict) -> dict:
    """The comparison for ``--json`` (SI values, no display scale)."""
    return {**data, "rows": [{k: v for k, v in r.items() if k != "scale"} for r in data["rows"]]}


def write_figure(data: dict, path: Path, metrics: tuple[str, ...] = ("TRE", "TOE", "TJM")) -> Path:
    """Grouped bars: each metric per tracker, a bar per run."""
    import numpy as np

    from twin.report.figures import save_figure, subplots

    runs = [Path(r["path"]).name for r in data["runs"]]
    fig, axes = subplots(1, len(metrics), figsize=(4.2 * len(metrics), 3.4), squeeze=False)
    for ax, metric in zip(axes[0], metrics, strict=True):
        rows = [r for r in data["rows"] if r["metric"] == metric]
        x = np.arange(len(rows))
        width = 0.8 / max(len(runs), 1)
        for i, run in enumerate(runs):
            values = [
                np.nan if r["values"][i] is None else r["values"][i] * r["scale"] for r in rows
            ]
            ax.bar(x + (i - (len(runs) - 1) / 2) * width, values, width, label=run)
        ax.set_xticks(x, [r["tracker"] for r in rows], rotation=30, ha="right", fontsize=8)
        ax.set_title(f"{metric} ({rows[0]['unit']})" if rows else metric)
    axes[0][0].legend(fontsize=7)
    return save_figure(fig, path)


def compare_runs(a: Path, b: Path) -> str:
    """Two runs as a Markdown table (``render_markdown`` of ``compare_data``)."""
    return render_markdown(compare_data([Path(a), Path(b)]))
