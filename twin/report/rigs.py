"""Many rig instances of one scenario (``twin bench --rigs N``): every cell of
results.json across the rigs, as its median and 5-95 % band, which is what
a lab building this rig should expect; then beside the paper's values.

``rigs.json`` holds, per tracker, the flattened cells (``static/overall/tre/
norm/mean`` ...) with ``median``, ``p05``, ``p95``, ``n`` and every rig's
value, in SI units like results.json.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from twin.config import read_json_table
from twin.errors import TwinError
from twin.output import write_json, write_text
from twin.results import Results

SCHEMA = "tracking-twin/rigs/1"


class RigsError(TwinError, ValueError):
    """rigs.json is missing or not a summary of rigs; the message says which."""


@dataclass(frozen=True)
class RigCell:
    """One cell of results.json across the rigs (SI units): its median and 5-95 %
    band over the rigs that have it, how many do, and each rig's value (None: none)."""

    median: float | None
    p05: float | None
    p95: float | None
    n: int
    values: tuple[float | None, ...]


@dataclass(frozen=True)
class RigsSummary:
    """What ``twin bench --rigs N`` found (``rigs.json``): per tracker, every cell by
    its path (``static/overall/tre/norm/mean``), and the paper beside it if asked."""

    scenario: str | None
    rigs: tuple[str, ...]
    trackers: dict[str, dict[str, RigCell]]
    paper: dict | None = None

    def cell(self, tracker: str, path: str) -> RigCell | None:
        return self.trackers.get(tracker, {}).get(path)


def read_rigs(folder: str | Path) -> RigsSummary:
    """The one reader of ``folder/rigs.json``; RigsError names what is wrong."""
    path = Path(folder) / "rigs.json"
    raw = read_json_table(path, RigsError, f"{folder} has no rigs.json: not a run of --rigs N")
    if raw.get("schema") != SCHEMA:
        raise RigsError(f"{path}: schema {raw.get('schema')!r}, expected {SCHEMA!r}")
    keys = ("median", "p05", "p95", "n", "values")
    try:
        trackers = {
            name: {p: RigCell(c["median"], c["p05"], c["p95"], int(c["n"]), tuple(c["values"]))
                   for p, c in cells.items()}
            for name, cells in raw["trackers"].items()
        }  # fmt: skip
    except (KeyError, TypeError, AttributeError, ValueError):
        raise RigsError(f"{path}: a cell without its {', '.join(keys)}") from None
    return RigsSummary(raw.get("scenario"), tuple(raw.get("rigs", ())), trackers, raw.get("paper"))


def leaves(node: object, prefix: str = "") -> dict[str, float]:
    """The numeric leaves of a results tree by their path (lists and bools skipped)."""
    out: dict[str, float] = {}
    if isinstance(node, dict):
        for k, v in node.items():
            out.update(leaves(v, f"{prefix}/{k}" if prefix else str(k)))
    elif isinstance(node, int | float) and not isinstance(node, bool):
        out[prefix] = float(node)
    return out


def aggregate(run_dirs: list[Path]) -> dict:
    """The cells of the runs' results.json, by tracker and path, across the runs."""
    results = [Results.load(d) for d in run_dirs]
    trackers: dict[str, dict[str, dict]] = {}
    for name in dict.fromkeys(n for r in results for n in r.trackers):
        per_rig = [leaves(r.raw["trackers"].get(name, {})) for r in results]
        cells: dict[str, dict] = {}
        for path in dict.fromkeys(p for leaves in per_rig for p in leaves):
            values = np.array([leaves.get(path, np.nan) for leaves in per_rig], float)
            finite = values[np.isfinite(values)]
            cells[path] = {
                "median": float(np.median(finite)) if finite.size else None,
                "p05": float(np.percentile(finite, 5)) if finite.size else None,
                "p95": float(np.percentile(finite, 95)) if finite.size else None,
                "n": int(finite.size),
                "values": [None if not np.isfinite(v) else float(v) for v in values],
            }
        trackers[name] = cells
    return {
        "schema": SCHEMA,
        "scenario": results[0].scenario if results else None,
        "rigs": [str(Path(d).name) for d in run_dirs],
        "trackers": trackers,
    }


def write_rigs(out: Path, run_dirs: list[Path]) -> dict:
    """``out/rigs.json`` of the runs in ``run_dirs``."""
    summary = aggregate(run_dirs)
    write_json(Path(out) / "rigs.json", summary, out, allow_nan=False)
    return summary


def lookup_of(summary: dict):
    """A ``twin.report.paper.Lookup`` over the rigs (``aggregate``'s summary): each
    rig's value of a cell."""

    def lookup(tracker: str, path: str) -> np.ndarray | None:
        cell = summary["trackers"].get(tracker, {}).get(path)
        if cell is None:
            return None
        return np.array([np.nan if v is None else v for v in cell["values"]], float)

    return lookup


def write_rigs_report(out: Path, run_dirs: list[Path], reference_name: str | None) -> Path:
    """``rigs.json`` and the report across rigs (``report.md``, ``report.html``): the
    paper's cells beside the rigs' median and band, the rankings, the rig folders."""

    from twin.reference import read_reference
    from twin.report import paper
    from twin.report.document import html_page
    from twin.report.tables import rig_as_built
    from twin.run_folder import read_run

    out = Path(out)
    summary = write_rigs(out, run_dirs)
    lines = [f"# {summary['scenario']} on {len(run_dirs)} rig instances", ""]
    lines += [
        "Each rig is one draw of every static error of the scenario's [realism] table "
        "(rig_seed, rig_seed + 1, ...); the twin's value of a cell is its median over the "
        "rigs, with the 5-95 % band: what a lab building this rig should expect. Each rig's "
        "own report: " + ", ".join(f"[{d.name}]({d.name}/report.md)" for d in run_dirs) + ".",
        "",
    ]
    metas = [read_run(d) for d in run_dirs]
    lines += rig_as_built(metas[0], [(m.realism or {}).get("rig_seed") for m in metas])
    bound = read_reference(run_dirs[0], reference_name) if run_dirs else None
    if bound is not None:
        reference, reference_name = bound.table, bound.id
        lookup = lookup_of(summary)
        found = paper.cells(reference, lookup)
        summary["paper"] = {
            "reference": reference_name,
            "summary": paper.summary(found),
            "rankings": paper.rankings(reference, lookup),
        }
        write_json(out / "rigs.json", summary, out, allow_nan=False)
        lines += paper.markdown(found, summary["paper"]["rankings"], band=True)
    md = "\n".join(lines) + "\n"
    write_text(out / "report.md", md, out)
    write_text(out / "report.html", html_page(md, out), out)
    return out / "report.md"
