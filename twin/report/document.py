"""The run report: ``report.md`` and a self-contained ``report.html`` (figures
embedded), assembled from the tables of ``twin/report/tables.py`` and the
figures of ``twin/report/figures.py``."""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

from twin.config import read_toml
from twin.report import paper, tables
from twin.results import Results
from twin.run_folder import read_meta
from twin.scenario import find_scenario


def _reference(meta: dict) -> dict | None:
    name = meta.get("reference")
    if not name:
        return None
    try:
        return read_toml(find_scenario(name))
    except (OSError, ValueError):
        return None


def _newest(meta: dict) -> dict | None:
    """The newest version of the run's reference (v2 has every configuration's row)."""
    name = meta.get("reference")
    if not name:
        return None
    family = name.rsplit("-v", 1)[0]
    ref = _reference({"reference": family})
    return ref if ref and ref.get("methods") else None


def render_markdown(run_dir: Path) -> str:
    """The report of a run folder (run.json and results.json) as Markdown."""
    run_dir = Path(run_dir)
    meta = read_meta(run_dir)
    results = Results.load(run_dir)
    lines = tables.run_summary(meta, results)
    static = results.static()
    reference = _reference(meta)
    cells = _newest(meta)  # the paper's per-configuration rows, beside each table
    paper_cells = tables.paper_values(cells) if cells else None
    if static:
        if cells:
            lines += [f"The paper's values (`{cells['id']}`) stand beside the run's in each "
                      "table: mean ± SD, mm and degrees.", ""]  # fmt: skip
        lines += tables.table2_fle_fre(static, paper_cells)
        lines += tables.table3_tre(static, paper_cells)
        lines += tables.table4_toe(static, paper_cells)
        lines += tables.table5_tjm(static, paper_cells)
        lines += tables.statistics(static, results.comparisons)
    dynamic = results.dynamic()
    if dynamic:
        lines += tables.dynamic_thd(dynamic)
    lines += tables.gt_uncertainty(results)
    if reference and "rankings" in reference:  # a v2 reference: every cell
        lookup = results.lookup
        lines += paper.markdown(paper.cells(reference, lookup), paper.rankings(reference, lookup),
                                band=False)  # fmt: skip
    elif reference:
        lines += tables.beside_paper(results, reference, meta["reference"])
    return "\n".join(lines) + "\n"


_LINK = re.compile(r"\[([^\]]+)\]\(([^)\s]+)\)")


def _inline(text: str) -> str:
    """The Markdown the report uses inside a line (links, **bold**, `code`) as HTML;
    links to a run's report.md point at its report.html."""
    out = html.escape(text)
    out = _LINK.sub(
        lambda m: f"<a href='{m[2].replace('report.md', 'report.html')}'>{m[1]}</a>", out
    )
    out = re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", out)
    return re.sub(r"`([^`]+)`", r"<code>\1</code>", out)


def html_page(md: str, run_dir: Path) -> str:
    """report.md as one HTML page: its tables, headings, lists and paragraphs; figures
    inlined and sized to the page."""
    body, rows, items = [], [], []
    for line in md.splitlines() + [""]:
        if line.startswith("|"):
            if set(line.replace("|", "")) <= {"-"}:
                continue
            tag = "th" if not rows else "td"
            cells = [c.strip() for c in line.strip("|").split("|")]
            rows.append("<tr>" + "".join(f"<{tag}>{_inline(c)}</{tag}>" for c in cells) + "</tr>")
            continue
        if rows:
            body.append("<table>" + "".join(rows) + "</table>")
            rows = []
        if line.startswith("- "):
            items.append(f"<li>{_inline(line[2:])}</li>")
            continue
        if items:
            body.append("<ul>" + "".join(items) + "</ul>")
            items = []
        if line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            body.append(f"<h{level}>{_inline(line.lstrip('# '))}</h{level}>")
        elif line.startswith("![") and "](figures/" in line:
            name = line.split("](")[1].rstrip(")")
            data = base64.b64encode((run_dir / name).read_bytes()).decode()
            body.append(
                f"<p><img alt='{html.escape(name)}' src='data:image/png;base64,{data}'></p>"
            )
        elif line:
            body.append(f"<p>{_inline(line)}</p>")
    style = (
        "body{font-family:sans-serif;max-width:70em;margin:auto}table{border-collapse:collapse}"
        "td,th{border:1px solid #bbb;padding:2px 6px;text-align:right}img{max-width:100%}"
    )
    title = html.escape(run_dir.name)
    page = f"<!doctype html><meta charset='utf-8'><title>{title}</title><style>{style}</style>"
    return page + "\n".join(body)


def write_report(run_dir: Path) -> tuple[Path, Path]:
    """Write ``figures/``, ``report.md`` and ``report.html``; returns the two reports."""
    from twin.report.figures import write_figures

    run_dir = Path(run_dir)
    figures = write_figures(run_dir)
    md = render_markdown(run_dir)
    if figures:
        md += (
            "\n## Figures\n\n" + "\n".join(f"![{f.stem}](figures/{f.name})" for f in figures) + "\n"
        )
    (run_dir / "report.md").write_text(md)
    (run_dir / "report.html").write_text(html_page(md, run_dir))
    return run_dir / "report.md", run_dir / "report.html"
