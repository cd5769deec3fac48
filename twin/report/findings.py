"""The report's opening section: what the run found, in sentences generated from
its results.json, so that a reader learns the answer before the tables.

For each headline metric the best and worst tracker with their 95 % intervals
and the test that separates the best from the runner-up (its unit, the frame or
the configuration, named), whether the GT's expanded uncertainty U_3D can tell
them apart, the predicted against the measured TRE, and, against the paper's
reference, the cells furthest from it.  mm and degrees, converted here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from twin.report.paper import headline
from twin.results import Results
from twin.units import DEG, MM

Lines = list[str]

#: Headline metrics: (label, path below a tracker, scale, unit, smaller is better).
HEADLINES = (
    ("static TRE", "static/overall/tre/norm", MM, "mm"),
    ("static TOE", "static/overall/toe/angle", DEG, "deg"),
    ("jitter (TJM, SD of the tip)", "static/overall/tjm/norm", MM, "mm"),
    ("dynamic THD_H", "dynamic/thd_h", MM, "mm"),
)


def _shown(mean: float, ci: list | None, scale: float, unit: str, what: str = "CI") -> str:
    text = f"{mean * scale:.3g} {unit}"
    if ci and None not in ci:
        # every metric here is a norm or a spread, never below 0: a t interval that
        # reaches below is cut there rather than shown as a negative error
        text += f" (95 % {what} {max(ci[0], 0.0) * scale:.3g} to {ci[1] * scale:.3g})"
    return text


def _test(comparisons: dict, a: str, b: str) -> str:
    """The frame-unit and configuration-unit tests of TRE between ``a`` and ``b``."""
    out = []
    for unit in ("frame", "configuration"):
        for t in comparisons.get("tre_norm", {}).get(unit, []):
            if set(t.get("groups", ())) == {a, b} and t.get("p_adjusted") is not None:
                out.append(f"{t['test']} by {unit} p = {t['p_adjusted']:.2g} ({t['stars']})")
                break
    return "; ".join(out)


def ranking(results: Results, path: str) -> list[tuple[str, float, list | None]]:
    """Trackers with a value at ``path``, best (smallest) first."""
    rows = []
    for name, tracker in results.trackers.items():
        cell = tracker.cell(*path.split("/"))
        if cell is not None and cell.mean is not None and math.isfinite(cell.mean):
            rows.append((name, cell.mean, list(cell.ci95) if cell.ci95 else None))
    return sorted(rows, key=lambda r: r[1])


def findings(
    results: Results, reference_cells: Sequence | None = None, realistic: bool = False,
    camera: str | None = None,
) -> Lines:  # fmt: skip
    """The "Findings" section of a run's report as Markdown lines; ``reference_cells``
    the paper's cells beside the run's (``twin.report.paper.cells``), ``realistic``
    whether the run's rig had error sources on (else the paper is no prediction),
    ``camera`` the device the run's camera is when it is not the paper's D435i."""
    lines = ["## Findings", ""]
    u3d = results.gt_uncertainty.get("U_3d")
    for label, path, scale, unit in HEADLINES:
        rows = ranking(results, path)
        if not rows:
            continue
        best, worst = rows[0], rows[-1]
        # THD is a maximum: its interval is where a re-run would put it, not a CI
        what = "of a re-run" if "thd" in path else "CI"
        text = f"- **{label}**: best `{best[0]}`, {_shown(best[1], best[2], scale, unit, what)}"
        if len(rows) > 1:
            second = rows[1]
            text += f"; worst `{worst[0]}`, {_shown(worst[1], worst[2], scale, unit, what)}"
            if path.startswith("static/overall/tre"):
                test = _test(results.comparisons, best[0], second[0])
                text += f". Against the runner-up `{second[0]}`: {test or 'no test recorded'}"
                if u3d is not None and abs(second[1] - best[1]) < u3d:
                    text += (f"; their difference ({abs(second[1] - best[1]) * MM:.3g} mm) is "
                             f"below the GT's U_3D ({u3d * MM:.3g} mm): not distinguishable "
                             "by this ground truth")  # fmt: skip
        lines.append(text + ".")
    lines += _detection(results) + _predicted(results)
    if reference_cells:
        lines += _against_paper(reference_cells, realistic, camera)
    lines += [
        "",
        "Intervals are over frames (a frame's errors are autocorrelated within a "
        "configuration: the configuration-unit test is the conservative one); THD's is "
        "where another run with this run's noise would put it. Lower is better for every "
        "figure above.",
        "",
    ]
    return lines


def _detection(results: Results) -> Lines:
    rates = []
    for name, tracker in results.trackers.items():
        for phase in ("static", "dynamic"):
            cell = tracker.node("static", "overall") if phase == "static" else tracker.node(phase)
            if isinstance(cell, dict) and cell.get("detection_rate") is not None:
                if cell["detection_rate"] < 1.0:
                    rates.append(f"`{name}` {cell['detection_rate']:.0%} {phase}")
    if not rates:
        return ["- **detection**: every tracker found the tool in every frame."]
    return [f"- **detection**: below 100 % for {', '.join(rates)}; misses are left out of "
            "the error figures and counted in the tables."]  # fmt: skip


def _predicted(results: Results) -> Lines:
    out = []
    for name, tracker in results.trackers.items():
        predicted = tracker.node("static", "overall", "predicted_tre")
        measured = tracker.node("static", "overall", "tre", "norm")
        if not (isinstance(predicted, dict) and isinstance(measured, dict)):
            continue
        p, m = predicted.get("value"), measured.get("rms")
        if p is None or m is None or not (math.isfinite(p) and math.isfinite(m)):
            continue
        out.append(f"`{name}` predicted {p * MM:.3g} mm RMS, measured {m * MM:.3g} mm")
    if not out:
        return []
    return [f"- **predicted against measured TRE** (Fitzpatrick's eq. 46 from the random "
            f"part of the measured FLE): {'; '.join(out)}. A measured TRE well above its "
            "prediction is a systematic error the prediction cannot see."]  # fmt: skip


def _against_paper(cells: Sequence, realistic: bool, camera: str | None = None) -> Lines:
    """The paper's headline cells (norms and angles, not per-axis components)."""
    rated = headline(cells)
    if not rated:
        return []
    within = sum(1 for c in rated if 0.5 <= c.ratio <= 2.0)
    far = sorted(rated, key=lambda c: -abs(math.log(c.ratio)))[:3]
    shown = "; ".join(
        f"{c.metric} of method {c.method} (`{c.tracker}`) at {c.config}: "
        f"{c.twin:.3g} against {c.paper:.3g} {c.unit} ({c.ratio:.2g}x)"
        for c in far
    )
    caveat = (
        ""
        if realistic
        else (
            " This run's rig is exactly its CAD (no `[realism]` source on), so it is no "
            "prediction of the paper's rig: `--scenario paper-rig` is."
        )
    )
    if camera:
        caveat += f" The paper's camera is the D435i; this run's is the {camera}."
    return [f"- **against the paper** (norms per configuration and overall): {within} of "
            f"{len(rated)} cells within x2; furthest: {shown}.{caveat}"]  # fmt: skip
