"""``twin compare RUN_A RUN_B``: two runs side by side (the twin against the
real rig, or two tracker settings), per tracker and metric, with the
difference flagged when it is below the GT's U_3D."""

from __future__ import annotations

import json
from pathlib import Path

MM, DEG = 1e3, 57.29577951308232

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


def _get(d: dict, path: tuple[str, ...]) -> float | None:
    for key in path:
        if not isinstance(d, dict) or key not in d:
            return None
        d = d[key]
    return d if isinstance(d, int | float) else None


def load(run: Path) -> dict:
    path = Path(run) / "results.json"
    if not path.exists():
        raise FileNotFoundError(f"{run} has no results.json: run `twin report {run}` first")
    return json.loads(path.read_text())


def compare_runs(a: Path, b: Path) -> str:
    """Markdown table of both runs' figures, the difference, and its distinguishability."""
    ra, rb = load(a), load(b)
    U = ra["gt_uncertainty"]["U_3d"]
    lines = [
        f"# {Path(a).name} ({ra['scenario']}) against {Path(b).name} ({rb['scenario']})",
        "",
        f"Differences of lengths below the GT's U_3D = {U * MM:.3f} mm are not distinguishable.",
        "",
        "| tracker | metric | A | B | B - A | distinguishable |",
        "|---|---|---|---|---|---|",
    ]
    for name in dict.fromkeys(list(ra["trackers"]) + list(rb["trackers"])):
        ta, tb = ra["trackers"].get(name, {}), rb["trackers"].get(name, {})
        for label, path, scale, unit in ROWS:
            va, vb = _get(ta, path), _get(tb, path)
            if va is None and vb is None:
                continue
            fa = "n/a" if va is None else f"{va * scale:.3f} {unit}"
            fb = "n/a" if vb is None else f"{vb * scale:.3f} {unit}"
            diff, flag = "", ""
            if va is not None and vb is not None:
                diff = f"{(vb - va) * scale:+.3f}"
                if unit == "mm":
                    flag = "yes" if abs(vb - va) > U else "**no**"
            lines.append(f"| {name} | {label} | {fa} | {fb} | {diff} | {flag} |")
    return "\n".join(lines) + "\n"
