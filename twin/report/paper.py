"""The run beside the paper, cell by cell: every value of the reference file
(``scenarios/paper-reference-v2.toml``: Tables 2-5 per configuration and
overall, and the dynamic THD) against the same quantity of the twin, as one
run gives it or as the median and 5-95 % band over rig instances
(``twin bench --rigs N``); their ratio, a mark outside x2, and the paper's
rankings of the methods, each agreed or not.

Like with like: TJM is compared as the paper's +-3 sigma band (6 x SD,
docs/metrics.md); the TOE components as magnitudes (the paper prints them so);
method 3's FLE and FRE in mm as the paper gives them (the ray distances of
docs/metrics.md).  mm and degrees here, at the edge.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from twin.units import DEG, MM

CONFIGS = ("C1", "C2", "C3", "C4", "C5")

#: The twin's values of a cell by tracker and results path, one per rig (one for a
#: single run; NaN for a rig without it), or None where no run has it.
Lookup = Callable[[str, str], np.ndarray | None]


@dataclass(frozen=True)
class Cell:
    """One paper cell beside the twin's value."""

    table: str
    metric: str
    method: int
    tracker: str
    config: str
    paper: float
    twin: float | None
    p05: float | None
    p95: float | None
    unit: str

    @property
    def ratio(self) -> float | None:
        if self.twin is None or self.paper == 0:
            return None
        return self.twin / self.paper

    @property
    def within_x2(self) -> bool | None:
        r = self.ratio
        return None if r is None else 0.5 <= r <= 2.0

    @property
    def in_band(self) -> bool | None:
        if self.p05 is None or self.p95 is None:
            return None
        lo, hi = sorted((self.p05, self.p95))
        return lo <= self.paper <= hi

    @property
    def overall(self) -> bool:
        return self.config == "all"


def _path(metric: str, config: str) -> tuple[str, float, Callable[[float], float]]:
    """The results path of a paper metric, its scale to mm/deg, and a transform."""
    where = "static/overall" if config == "all" else f"static/configurations/{config}"
    same = abs if metric.startswith("toe_") else (lambda v: v)
    if metric in ("fle", "fre"):
        return f"{where}/{metric}/mean", MM, same
    if metric.startswith("tre_"):
        return f"{where}/tre/{metric[-1]}/mean", MM, same
    if metric == "tre":
        return f"{where}/tre/norm/mean", MM, same
    if metric.startswith("toe_"):
        return f"{where}/toe/{metric[-1]}/mean", DEG, same
    if metric == "toe":
        return f"{where}/toe/angle/mean", DEG, same
    axis = metric[4:] if metric.startswith("tjm_") else "norm"
    if config == "all":
        return f"static/overall/tjm/{axis}/mean", 6 * MM, same
    inner = f"sd/{axis}" if axis != "norm" else "norm"
    return f"{where}/tjm/{inner}", 6 * MM, same


#: A monocular method's FLE and FRE in mm (the paper's method 3): the ray distances
#: of docs/metrics.md, read where the method has no 3D FLE.
MONOCULAR_MM = {"fle": "fle_mm", "fre": "fre_mm"}


def cells(reference: dict, lookup: Lookup) -> list[Cell]:
    """Every reference cell with the twin's value beside it."""
    trackers = {int(m): name for name, m in reference["methods"].items()}
    out: list[Cell] = []
    for table in ("table2", "table3", "table4", "table5"):
        for metric, by_method in reference.get(table, {}).items():
            for m_key, by_config in by_method.items():
                method = int(m_key)
                tracker = trackers.get(method)
                for config, value in by_config.items():
                    if config not in (*CONFIGS, "all"):
                        continue
                    paper = value[0] if isinstance(value, list) else value
                    path, scale, f = _path(metric, config)
                    if metric in MONOCULAR_MM and tracker and _missing(lookup(tracker, path)):
                        # a monocular method: its FLE and FRE in mm are the ray distances
                        path = path.replace(f"/{metric}/", f"/{MONOCULAR_MM[metric]}/")
                    unit = "deg" if metric.startswith("toe") else "mm"
                    out.append(_cell(table, metric, method, tracker, config, paper, path,
                                     scale, f, unit, lookup))  # fmt: skip
    for metric, by_method in reference.get("thd", {}).items():
        for m_key, paper in by_method.items():
            method = int(m_key)
            tracker = trackers.get(method)
            out.append(_cell("thd", metric, method, tracker, "all", paper, f"dynamic/{metric}",
                             MM, lambda v: v, "mm", lookup))  # fmt: skip
    return out


def _missing(got: np.ndarray | None) -> bool:
    return got is None or not np.isfinite(np.asarray(got, float)).any()


def _cell(table, metric, method, tracker, config, paper, path, scale, f, unit, lookup) -> Cell:
    got = lookup(tracker, path) if tracker else None
    values = None if got is None else np.asarray([f(v) * scale for v in got], float)
    if values is None or not np.isfinite(values).any():
        return Cell(table, metric, method, tracker or "-", config, paper, None, None, None, unit)
    values = values[np.isfinite(values)]
    lo, hi = (float(np.percentile(values, q)) for q in (5, 95)) if len(values) > 1 else (None,) * 2
    return Cell(table, metric, method, tracker, config, paper, float(np.median(values)), lo, hi,
                unit)  # fmt: skip


def rankings(reference: dict, lookup: Lookup) -> list[dict]:
    """The paper's orderings of the methods, each with the twin's and whether they agree."""
    trackers = {int(m): name for name, m in reference["methods"].items()}
    quantities = {
        "tre": "static/overall/tre/norm/mean",
        "tjm": "static/overall/tjm/norm/mean",
        "toe": "static/overall/toe/angle/mean",
        "thd_s": "dynamic/thd_s",
    }
    out = []
    for key, method in reference.get("rankings", {}).items():
        kind, quantity = key.split("_", 1)
        values = {}
        for m, name in trackers.items():
            got = lookup(name, quantities[quantity])
            if got is not None and np.isfinite(got).any():
                values[m] = float(np.nanmedian(got))
        if len(values) < 2:
            out.append({"ranking": key, "paper": method, "twin": None, "agrees": None})
            continue
        pick = min if kind == "best" else max
        twin = pick(values, key=values.get)
        out.append({"ranking": key, "paper": method, "twin": twin, "agrees": twin == method})
    return out


def summary(found: list[Cell]) -> dict:
    """The counts the realism issue asks for: overall cells within x2 and in the band,
    per-configuration TRE and TOE norms within x2."""
    overall_metrics = {"tre", "toe", "tjm", "fle", "fre", "thd_s", "thd_t", "thd_h"}
    overall = [c for c in found if c.overall and c.metric in overall_metrics]
    per_config = [c for c in found if not c.overall and c.metric in ("tre", "toe")]

    def share(cs: list[Cell], attr: str) -> dict:
        judged = [getattr(c, attr) for c in cs if getattr(c, attr) is not None]
        return {"cells": len(cs), "judged": len(judged), "yes": int(sum(judged))}

    return {
        "overall_within_x2": share(overall, "within_x2"),
        "overall_in_band": share(overall, "in_band"),
        "per_configuration_tre_toe_within_x2": share(per_config, "within_x2"),
        "all_within_x2": share(found, "within_x2"),
    }


def headline(found: Sequence[Cell]) -> list[Cell]:
    """The paper's headline cells the twin has a ratio for: norms and angles (not the
    per-axis components), per configuration and overall, THD's too."""
    return [c for c in found if c.ratio is not None and c.ratio > 0
            and not c.metric.endswith(("_x", "_y", "_z"))]  # fmt: skip


#: The columns of ``paper_cells.csv``, a run's every cell beside the paper.
CELL_COLUMNS = ("table", "metric", "method", "tracker", "config", "unit", "paper", "twin",
                "p05", "p95", "ratio", "within_x2")  # fmt: skip


def cells_csv(found: Sequence[Cell]) -> str:
    """Every cell beside the paper as CSV (``CELL_COLUMNS``; mm and degrees)."""
    import csv
    import io

    text = io.StringIO()
    w = csv.writer(text, lineterminator="\n")
    w.writerow(CELL_COLUMNS)
    for c in _in_order(found):
        w.writerow([c.table, c.metric, c.method, c.tracker, c.config, c.unit, f"{c.paper:.6g}",
                    *("" if v is None else f"{v:.6g}" for v in (c.twin, c.p05, c.p95, c.ratio)),
                    "" if c.within_x2 is None else int(c.within_x2)])  # fmt: skip
    return text.getvalue()


def _in_order(found: Sequence[Cell]) -> list[Cell]:
    return sorted(found, key=lambda c: (not c.overall, c.table, c.metric, c.method, c.config))


def _fmt(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.3f}"


def markdown(
    found: list[Cell], ranks: list[dict], band: bool, cells_file: str | None = None
) -> list[str]:
    """The paper table (overall cells first, then per configuration) and the rankings;
    with ``cells_file`` (the run's CSV of every cell) one agreement count, the headline
    cells', and a link to the file in place of the table."""
    if cells_file is not None:
        rated = headline(found)
        within = sum(1 for c in rated if c.within_x2)
        lines = ["## Beside the paper", "",
                 f"{within} of the paper's {len(rated)} headline cells (norms and angles, per "
                 f"configuration and overall) are within x2 of this run's. Every cell, the "
                 f"components too, with its ratio: [{cells_file}]({cells_file}).", ""]  # fmt: skip
        return lines + _toe_note(found) + _rankings(ranks) + [""]
    s = summary(found)
    lines = ["## Beside the paper, cell by cell", ""]
    for key, label in (
        ("overall_within_x2", "overall cells within x2 of the paper"),
        ("overall_in_band", "overall cells whose paper value lies in the rigs' 5-95 % band"),
        ("per_configuration_tre_toe_within_x2", "per-configuration TRE and TOE within x2"),
        ("all_within_x2", "all comparable cells within x2"),
    ):
        d = s[key]
        if d["judged"]:
            lines.append(f"- {label}: {d['yes']} of {d['judged']}")
    lines += _toe_note(found) + _rankings(ranks)
    header = "| table | metric | method | tracker | C | paper | twin | "
    header += "5-95 % band | " if band else ""
    lines += ["", header + "ratio | x2 |", "|" + "---|" * (10 if band else 9)]
    for c in _in_order(found):
        mark = "" if c.within_x2 is None else ("" if c.within_x2 else "outside")
        row = [c.table, c.metric, str(c.method), c.tracker, c.config, f"{c.paper:.3f}",
               _fmt(c.twin)]  # fmt: skip
        if band:
            row.append("n/a" if c.p05 is None else f"{c.p05:.3f} to {c.p95:.3f}")
        row += ["n/a" if c.ratio is None else f"{c.ratio:.2f}", mark]
        lines.append("| " + " | ".join(row) + " |")
    return lines + [""]


def _toe_note(found: Sequence[Cell]) -> list[str]:
    toe = [c for c in found if c.metric == "toe" and c.ratio is not None]
    low = [c for c in toe if c.ratio < 0.5]
    if not low:
        return []
    return [
        f"- TOE below half the reference's in {len(low)} of {len(toe)} cells.  A marker's "
        "localisation error (every source the twin models) turns the pose about the "
        "markers and moves the tip with it; a TOE that leaves the tip in place, as the "
        "paper's does, is a rotation about the tip (docs/scenarios.md, twin calibrate)"
    ]


def _rankings(ranks: list[dict]) -> list[str]:
    """The paper's rankings of the methods against the twin's."""
    lines = ["", "| ranking | paper | twin | agrees |", "|---|---|---|---|"]
    for r in ranks:
        agrees = "n/a" if r["agrees"] is None else ("yes" if r["agrees"] else "no")
        twin = "n/a" if r["twin"] is None else f"method {r['twin']}"
        lines.append(f"| {r['ranking']} | method {r['paper']} | {twin} | {agrees} |")
    return lines


#: The metrics of each table, for a reference made from a run.
TABLE_METRICS = {
    "table2": ("fle", "fre"),
    "table3": ("tre_x", "tre_y", "tre_z", "tre"),
    "table4": ("toe_x", "toe_y", "toe_z", "toe"),
    "table5": ("tjm_x", "tjm_y", "tjm_z", "tjm"),
}


def reference_from_run(lookup: Lookup, trackers: Sequence[str], configs: Sequence[str]) -> dict:
    """A reference in the paper file's format from a run's results (a real rig's, say):
    every cell it has, per tracker and configuration, in mm and degrees."""
    ref: dict = {"methods": {name: i + 1 for i, name in enumerate(trackers)}}
    for i, name in enumerate(trackers):
        m = str(i + 1)
        for table, metrics in TABLE_METRICS.items():
            for metric in metrics:
                for config in (*configs, "all"):
                    path, scale, f = _path(metric, config)
                    got = lookup(name, path)
                    if _missing(got) and metric in MONOCULAR_MM:
                        got = lookup(name, path.replace(f"/{metric}/", f"/{MONOCULAR_MM[metric]}/"))
                    if _missing(got):
                        continue
                    value = float(np.nanmedian([f(v) * scale for v in got]))
                    ref.setdefault(table, {}).setdefault(metric, {}).setdefault(m, {})[config] = [
                        value,
                        0.0,
                    ]
        for metric in ("thd_s", "thd_t", "thd_h"):
            got = lookup(name, f"dynamic/{metric}")
            if got is not None and np.isfinite(got).any():
                ref.setdefault("thd", {}).setdefault(metric, {})[m] = float(np.nanmedian(got) * MM)
    return ref
