"""The report opens with what the run found, generated from its results: on the
quick run it names the best and worst TRE method with their figures, and it
changes when the results change."""

import json
import re

import pytest

from twin.cli import main
from twin.report.document import ALT, CAPTIONS, render_markdown

#: Heavy: left out of the quick inner loop (`pytest -m "not slow"`).
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("findings") / "quick"
    argv = ["-q", "bench", "--quick", "--trackers", "ir-pnp,rgbd-spheres", "--out", str(out)]
    assert main(argv) == 0
    return out


def findings_of(md: str) -> str:
    start = md.index("## Findings")
    return md[start : md.index("\n## ", start + 1)]


def test_the_findings_name_the_best_and_worst_tre_with_the_runs_own_figures(quick):
    md = (quick / "report.md").read_text()
    assert md.index("## Findings") < md.index("## FLE and FRE (Table 2)")
    text = findings_of(md)
    results = json.loads((quick / "results.json").read_text())["trackers"]
    tre = {n: results[n]["static"]["overall"]["tre"]["norm"]["mean"] * 1e3 for n in results}
    # the passive spheres' depth is their front surface: rgbd-spheres is ~8 mm off
    assert tre["ir-pnp"] < 1.0 < 5.0 < tre["rgbd-spheres"]
    line = next(ln for ln in text.splitlines() if ln.startswith("- **static TRE**"))
    assert f"best `ir-pnp`, {tre['ir-pnp']:.3g} mm" in line
    assert f"worst `rgbd-spheres`, {tre['rgbd-spheres']:.3g} mm" in line
    assert re.search(r"welch-t by frame p = \S+ \(\*+\)", line)  # the test that separates them
    assert "no prediction of the paper's rig" in text  # the ideal twin, said so
    assert (quick / "figures" / "tre_time.png").is_file()  # the dynamic test's, over time
    page = (quick / "report.html").read_text()
    drawn = 0
    for stem, caption in CAPTIONS.items():
        if (quick / "figures" / f"{stem}.png").is_file():
            drawn += 1
            assert f"![{ALT[stem]}](figures/{stem}.png)\n\n*{caption}*" in md
            assert f'<figure><img alt="{ALT[stem]}" src="data:image/png' in page
            assert f"<figcaption>{caption}</figcaption>" in page
    assert drawn == page.count("<figure>") == 5
    assert "paper-reference-v1" not in md  # one paper reference throughout (v2)


def test_the_report_states_one_agreement_with_the_paper(quick):
    """The findings and the paper section give the same count of headline cells within
    x2, which paper_cells.csv bears out; the cell-by-cell table is that file."""
    import csv

    md = (quick / "report.md").read_text()
    said = re.findall(
        r"(\d+) of (?:the paper's )?(\d+) (?:headline )?cells(?: \([^)]*\))?(?: are)? within x2", md
    )
    assert len(said) == 2 and said[0] == said[1], said
    rows = list(csv.DictReader(open(quick / "paper_cells.csv")))
    headline = [r for r in rows if r["ratio"] and float(r["ratio"]) > 0
                and not r["metric"].endswith(("_x", "_y", "_z"))]  # fmt: skip
    within = sum(0.5 <= float(r["ratio"]) <= 2.0 for r in headline)
    assert (str(within), str(len(headline))) == said[0]
    assert len(rows) > len(headline) and "| table3 | tre |" not in md


def test_the_findings_change_when_the_results_change(quick):
    path = quick / "results.json"
    original = path.read_text()
    try:
        data = json.loads(original)
        data["trackers"]["ir-pnp"]["static"]["overall"]["tre"]["norm"]["mean"] = 0.05
        data["trackers"]["ir-pnp"]["static"]["overall"]["detection_rate"] = 0.5
        path.write_text(json.dumps(data))
        text = findings_of(render_markdown(quick))
        line = next(ln for ln in text.splitlines() if ln.startswith("- **static TRE**"))
        assert "best `rgbd-spheres`" in line and "worst `ir-pnp`, 50 mm" in line
        assert "below 100 % for `ir-pnp` 50% static" in text
    finally:
        path.write_text(original)


def test_a_run_on_another_camera_says_the_paper_had_the_d435i(quick):
    """The paper's cells beside a run on another camera: the findings say whose camera
    each side had, so a ratio is not read as a prediction of the paper's D435i."""
    path = quick / "run.json"
    original = path.read_text()
    try:
        assert "The paper's camera is the D435i" not in findings_of(render_markdown(quick))
        path.write_text(
            json.dumps(
                {**json.loads(original), "camera": "d415", "camera_device": "Intel RealSense D415"}
            )
        )
        md = render_markdown(quick)
        assert "The paper's camera is the D435i; this run's is the Intel RealSense D415." in (
            findings_of(md)
        )
        assert "Camera: Intel RealSense D415 (`d415`)." in md
    finally:
        path.write_text(original)


def test_an_interval_of_a_spread_is_cut_at_zero():
    """A t interval of jitters near 0 reached below it (-1.09e-07 mm): no negative error."""
    from twin.report.findings import _shown

    assert _shown(6.17e-11, [-1.09e-10, 2.33e-10], 1e3, "mm") == (
        "6.17e-08 mm (95 % CI 0 to 2.33e-07)"
    )
