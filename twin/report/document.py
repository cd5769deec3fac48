"""The run report: ``report.md`` and a self-contained ``report.html`` (figures
embedded), assembled from the tables of ``twin/report/tables.py`` and the
figures of ``twin/report/figures.py``."""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

from twin.camera_spec import DEFAULT_CAMERA
from twin.output import write_text
from twin.reference import read_reference
from twin.report import paper, tables
from twin.report.findings import findings
from twin.results import Results
from twin.run_folder import RunInfo, read_frames, read_programmed_path, read_run

#: The report's table of every paper cell beside the run's, a file beside it.
PAPER_CELLS = "paper_cells.csv"


def render_markdown(run_dir: Path) -> str:
    """The report of a run folder (run.json and results.json) as Markdown."""
    return report_parts(Path(run_dir), read_run(run_dir), Results.load(run_dir))[0]


def report_parts(run_dir: Path, meta: RunInfo, results: Results) -> tuple[str, dict[str, str]]:
    """The report of the run in ``run_dir``, read as ``meta`` and ``results``: its
    Markdown and the files it links to, by name (``PAPER_CELLS``: every paper cell)."""
    files: dict[str, str] = {}
    static = results.static()
    # One paper reference throughout, the run's own (its reference.toml): the newest
    # version of the one its scenario names when that has every cell (v2)
    bound = read_reference(run_dir, meta.reference)
    reference = bound.table if bound is not None else None
    cells = reference if bound is not None and bound.has_cells else None
    paper_cells = tables.paper_values(cells) if cells else None
    every_cell = bound is not None and bound.has_rankings
    compared = paper.cells(reference, results.lookup) if every_cell else None
    lines = tables.run_summary(meta, results)
    if meta.score:  # a scored external log: what was scored, and how
        lines += tables.scored_log(meta.score)
    other = None
    if meta.camera != DEFAULT_CAMERA:  # the paper's camera
        other = meta.camera_device or meta.camera
    lines += findings(results, compared, realistic=bool(meta.realism), camera=other)
    lines += tables.rig_as_built(meta)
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
    if compared is not None:  # a v2 reference: every cell, in the file beside the report
        files[PAPER_CELLS] = paper.cells_csv(compared)
        ranks = paper.rankings(reference, results.lookup)
        lines += paper.markdown(compared, ranks, band=False, cells_file=PAPER_CELLS)
    elif reference:
        lines += tables.beside_paper(results, reference, reference.get("id", meta.reference))
    return "\n".join(lines) + "\n", files


#: What each figure shows, printed under it.
CAPTIONS = {
    "tre": "TRE at the tooltip per static configuration: the mean of the per-frame norms with "
    "its 95 % CI over the frames; stars beside a tracker: Kruskal-Wallis across its "
    "configurations. A log axis where one tracker's TRE is over ten times another's.",
    "fle_fre": "FLE and FRE per configuration, for the methods that measure their markers in "
    "3D (mean and 95 % CI). FRE is the fit's residual, a diagnostic: it does not predict TRE.",
    "jitter": "The estimated tooltip about its mean over each static configuration's frames, "
    "per axis of the lens frame (mm): the jitter that TJM summarises. z is along the view.",
    "trajectories": "The dynamic test: the tracked tooltip (points) against the programmed "
    "path (line) in the lens frame, seen from the front (x, y) and from above (x, z); THD "
    "measures the gaps and the outliers between them.",
    "tre_time": "The dynamic test's TRE frame by frame: the tracked tooltip's distance from the "
    "true one (mm) over the loop, per tracker; a cross at the foot of the axis where a frame "
    "lost the tool.",
}

#: What each figure draws, for a reader who cannot see it (its alt text).
ALT = {
    "tre": "Grouped bars: each tracker's mean TRE per static configuration, with 95 % CIs",
    "fle_fre": "Two panels of grouped bars: FLE and FRE per configuration and tracker",
    "jitter": "A grid of line plots, a configuration a row and a tracker a column: the "
    "tooltip's offset from its mean along x, y and z over the frames",
    "trajectories": "Scatter of the tracked tooltip over the programmed path's line, seen "
    "from the front and from above, one column per tracker",
    "tre_time": "Lines of each tracker's TRE against time over the dynamic loop",
}

STYLE = (
    "body{font-family:sans-serif;max-width:70em;margin:auto;padding:0 1em}"
    "table{border-collapse:collapse;margin:0.5em 0}"
    "td,th{border:1px solid #bbb;padding:2px 6px;text-align:right}img{max-width:100%}"
    "figure{margin:1em 0}figcaption{font-size:0.9em;color:#333}"
)
_FIGURE = re.compile(r'<img alt="([^"]*)" src="([^"]*)"\s*/?>')
_HREF = re.compile(r'href="([^"]*)"')
#: Link targets a report keeps: the web, and paths within the run (no scheme).
SAFE_SCHEMES = ("http:", "https:")


def _markdown(md: str) -> str:
    """Markdown to HTML with raw HTML off: a scenario's description or a configuration's
    name is text, never markup (``<script>`` shows as written and runs nothing)."""
    import markdown

    converter = markdown.Markdown(extensions=["tables"], output_format="html")
    converter.preprocessors.deregister("html_block")
    converter.inlinePatterns.deregister("html")
    return converter.convert(md)


def html_page(md: str, run_dir: Path) -> str:
    """report.md as one HTML page through Python-Markdown (tables), raw HTML off:
    figures inlined from the run's own ``figures/`` only (any other image is dropped,
    so a report embeds no file from outside its run), links kept for http(s) and
    paths within the run, a run's report.md pointed at its report.html."""
    body = _markdown(md)
    figures = (run_dir / "figures").resolve()

    def inline(m: re.Match) -> str:
        path = (run_dir / m[2]).resolve()
        if path.parent != figures or path.suffix != ".png" or not path.is_file():
            return html.escape(f"[image {m[2]} not shown: not one of this run's figures]")
        data = base64.b64encode(path.read_bytes()).decode()
        return f'<img alt="{m[1]}" src="data:image/png;base64,{data}">'

    def link(m: re.Match) -> str:
        target = html.unescape(m[1]).strip().lower()
        scheme = re.match(r"[a-z][a-z0-9+.-]*:", target)
        if scheme and not target.startswith(SAFE_SCHEMES):
            return 'href="#"'  # javascript:, data:, file: ... lead nowhere
        return m[0]

    body = _FIGURE.sub(inline, body)
    # a figure and the caption under it (report.md's image, then its italic line)
    body = re.sub(r"<p>(<img [^>]*>)</p>\s*<p><em>(.*?)</em></p>",
                  r"<figure>\1<figcaption>\2</figcaption></figure>", body, flags=re.S)  # fmt: skip
    body = _HREF.sub(link, body)
    body = re.sub(r'href="([^"]*)report\.md"', r'href="\1report.html"', body)
    title = html.escape(run_dir.name)
    return (
        f"<!doctype html><html><head><meta charset='utf-8'><title>{title}</title>"
        f"<style>{STYLE}</style></head><body>\n{body}\n</body></html>\n"
    )


def write_report(run_dir: Path) -> tuple[Path, Path]:
    """Write ``figures/``, ``report.md`` and ``report.html``; returns the two reports."""
    from twin.report.figures import write_figures

    run_dir = Path(run_dir)
    meta, results = read_run(run_dir), Results.load(run_dir)
    programmed = {n: read_programmed_path(run_dir, n) for n in meta.trackers}
    figures = write_figures(run_dir / "figures", results, read_frames(run_dir), programmed)
    md, files = report_parts(run_dir, meta, results)
    if figures:
        md += "\n## Figures\n\n" + "\n".join(
            f"![{ALT.get(f.stem, f.stem)}](figures/{f.name})\n\n*{CAPTIONS.get(f.stem, f.stem)}*\n"
            for f in figures
        )
    for name, text in files.items():
        write_text(run_dir / name, text, run_dir)
    write_text(run_dir / "report.md", md, run_dir)
    write_text(run_dir / "report.html", html_page(md, run_dir), run_dir)
    return run_dir / "report.md", run_dir / "report.html"
