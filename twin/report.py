"""The run report (``report.md`` and ``report.html``), laid out like the
paper's Tables 2-5 plus a THD table, with the statistics, the GT uncertainty
and the paper's published values side by side.  Millimetres and degrees:
converted here, at the edge.
"""

from __future__ import annotations

import base64
import html
import json
import tomllib
from pathlib import Path

import numpy as np

from twin.scenario import find_scenario

MM, DEG = 1e3, 180.0 / np.pi


def _ms(d: dict | None, scale: float) -> str:
    """'mean ± SD' of a summary dict, or the reason it is missing."""
    if not d or d.get("mean") is None:
        return "n/a" + (f" ({d['reason']})" if d and d.get("reason") else "")
    sd = d.get("sd")
    return (
        f"{d['mean'] * scale:.3f} ± {sd * scale:.3f}"
        if sd is not None
        else f"{d['mean'] * scale:.3f}"
    )


def _paper(v: object) -> str:
    """A paper value: [mean, SD], a single number, or n/a."""
    if v is None:
        return "n/a"
    return f"{v[0]:.3f} ± {v[1]:.3f}" if isinstance(v, list) else f"{v:.3f}"


def _num(v: float | None, scale: float) -> str:
    """A scaled number to 3 decimals, or n/a."""
    return "n/a" if v is None else f"{v * scale:.3f}"


def _config_rows(static: dict, cells) -> list[list[str]]:
    """One row per tracker and configuration, then its 'all' row: [tracker, C, *cells(d)]."""
    return [
        [n, c, *cells(d)]
        for n, s in static.items()
        for c, d in [*s["configurations"].items(), ("all", s["overall"])]
    ]


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return out + [""]


def _reference(meta: dict) -> dict | None:
    name = meta.get("reference")
    if not name:
        return None
    try:
        return tomllib.loads(find_scenario(name).read_text())
    except (OSError, ValueError):
        return None


def render_markdown(run_dir: Path) -> str:
    run_dir = Path(run_dir)
    meta = json.loads((run_dir / "run.json").read_text())
    res = json.loads((run_dir / "results.json").read_text())
    trk = res["trackers"]
    lines = [f"# Benchmark run: {meta['scenario']}", "", meta.get("description", ""), ""]
    rtf = meta.get("real_time_factor")
    lines += [
        f"Seed {meta['seed']}, backend {meta['backend']}, status {meta['status']}, "
        f"started {meta['start']}, git {meta.get('git', '?')[:10]}.",
        f"Protocol {meta.get('protocol_s', 0):.1f} s at the cameras' frame rates in "
        f"{meta.get('wall_s', 0):.1f} s of wall time: real-time factor "
        f"{rtf:.3f}."
        if rtf
        else "",
        "",
    ]
    hw = meta.get("backend_info") or {}
    if meta["backend"] == "hardware" and hw:
        lines += [
            f"Rig: arm on {hw['port']} ({hw.get('arm') or '?'}), camera {hw['camera']} "
            f"({hw['camera_kind']}): {hw.get('frames_delivered', 0)} framesets, "
            f"{hw.get('frames_dropped', 0)} dropped; GT from {hw.get('gt_file') or 'none'} "
            "(static configurations; none in the dynamic phase).",
            "",
        ]
    lines += _table(
        [
            "tracker",
            "tool",
            "stream",
            "static frames",
            "static detection",
            "dynamic frames",
            "dynamic detection",
            "median track ms",
        ],
        [
            [
                n,
                r["tool"],
                r["stream"],
                str(r.get("static", {}).get("overall", {}).get("frames", "-")),
                f"{r['static']['overall']['detection_rate'] * 100:.1f} %" if "static" in r else "-",
                str(r.get("dynamic", {}).get("frames", "-")),
                f"{r['dynamic']['detection_rate'] * 100:.1f} %" if "dynamic" in r else "-",
                f"{r['track_ms_median']:.1f}",
            ]
            for n, r in trk.items()
        ],
    )
    static = {n: r["static"] for n, r in trk.items() if "static" in r}
    if static:
        lines += [
            "## FLE and FRE (Table 2), mm",
            "",
            "FRE is a fit diagnostic, not an accuracy figure: it does not predict TRE "
            "(Fitzpatrick 2009). PnP methods report the reprojection RMS (px) instead. "
            "FLE px is the image-space FLE: the detected minus the projected true centre.",
            "",
        ]
        rows = _config_rows(
            static,
            lambda d: [_ms(d["fle"], MM), _ms(d.get("fle_px"), 1.0), _ms(d["fre"], MM),
                       _ms(d["reprojection"], 1.0)],
        )  # fmt: skip
        lines += _table(["tracker", "C", "FLE", "FLE px", "FRE", "reprojection px"], rows)
        lines += [
            "## TRE at the tooltip (Table 3), mm",
            "",
            "Signed components: mean (bias) ± SD (spread). The norm column is the mean of the "
            "per-frame norms, not the norm of the mean.",
            "",
        ]
        rows = _config_rows(
            static,
            lambda d: [*(_ms(d["tre"][a], MM) for a in ("x", "y", "z", "norm")),
                       _num(d["tre"]["norm"].get("rms"), MM)],
        )  # fmt: skip
        lines += _table(["tracker", "C", "TRE_x", "TRE_y", "TRE_z", "TRE", "RMS"], rows)
        lines += [
            "Measured against predicted TRE (Fitzpatrick, West and Maurer 1998, eq. 46, "
            "from the measured FLE):",
            "",
        ]
        lines += _table(
            ["tracker", "measured TRE RMS", "predicted TRE RMS"],
            [
                [
                    n,
                    f"{s['overall']['tre']['norm']['rms'] * MM:.3f}"
                    if s["overall"]["tre"]["norm"].get("rms") is not None
                    else "n/a",
                    f"{s['overall']['predicted_tre']['value'] * MM:.3f}"
                    if s["overall"]["predicted_tre"]["value"] is not None
                    else f"n/a ({s['overall']['predicted_tre']['reason']})",
                ]
                for n, s in static.items()
            ],
        )
        lines += ["## TOE (Table 4), degrees", ""]
        rows = _config_rows(
            static, lambda d: [_ms(d["toe"][a], DEG) for a in ("x", "y", "z", "angle")]
        )
        lines += _table(["tracker", "C", "TOE_x", "TOE_y", "TOE_z", "TOE"], rows)
        lines += [
            "## TJM (Table 5), mm",
            "",
            "SD per axis (ddof 1) and its norm per configuration; the last row is the mean ± SD "
            "over configurations. Range: norm of the per-axis peak-to-peak; p95: 95th percentile "
            "of the distance from the mean tip.",
            "",
        ]
        rows = []
        for n, s in static.items():
            for c, d in s["configurations"].items():
                j = d["tjm"]
                sd = j["sd"]
                f = lambda v: f"{v * MM:.3f}" if v is not None else "n/a"  # noqa: E731
                rows.append(
                    [
                        n,
                        c,
                        f(sd["x"]),
                        f(sd["y"]),
                        f(sd["z"]),
                        f(j["norm"]),
                        f(j["ptp_norm"]),
                        f(j["p95"]),
                    ]
                )
            o = s["overall"]["tjm"]
            rows.append(
                [
                    n,
                    "all",
                    _ms(o["x"], MM),
                    _ms(o["y"], MM),
                    _ms(o["z"], MM),
                    _ms(o["norm"], MM),
                    "",
                    "",
                ]
            )
        lines += _table(["tracker", "C", "TJM_x", "TJM_y", "TJM_z", "TJM", "range", "p95"], rows)
        lines += [
            "## Statistics",
            "",
            "Kruskal-Wallis across configurations (unit: frame; frames within a "
            "configuration are autocorrelated, so p-values overstate the evidence):",
            "",
        ]
        lines += _table(
            ["tracker", "metric", "H", "p", ""],
            [
                [
                    n,
                    m,
                    f"{s['overall'][k]['statistic']:.1f}"
                    if s["overall"][k]["statistic"] is not None
                    else "n/a",
                    f"{s['overall'][k]['p']:.2e}" if s["overall"][k]["p"] is not None else "n/a",
                    s["overall"][k]["stars"],
                ]
                for n, s in static.items()
                for m, k in (("TRE", "kruskal_tre"), ("TOE", "kruskal_toe"))
            ],
        )
        for unit, tests in res["comparisons"]["tre_norm"].items():
            lines += [f"Pairwise on the TRE norm, unit {unit}, Holm-adjusted within each test:", ""]
            lines += _table(
                ["test", "pair", "n", "p", "p Holm", ""],
                [
                    [
                        t["test"],
                        " vs ".join(t["groups"]),
                        "/".join(map(str, t["n"])),
                        f"{t['p']:.2e}" if t["p"] is not None else "n/a",
                        f"{t['p_adjusted']:.2e}" if t["p_adjusted"] is not None else "n/a",
                        t["stars"],
                    ]
                    for t in tests
                ],
            )
    dynamic = {n: r["dynamic"] for n, r in trk.items() if "dynamic" in r}
    if dynamic:
        lines += [
            "## Dynamic test: THD, mm",
            "",
            "THD_S: the worst tracked point's distance from the programmed path (accuracy); THD_T: "
            "the worst gap along the path (coverage); after rigid ICP of the path to the "
            "tracked points.",
            "",
        ]
        f = lambda d, k: f"{d[k] * MM:.3f}" if d.get(k) is not None else "n/a"  # noqa: E731
        lines += _table(
            [
                "tracker",
                "points",
                "detection",
                "THD_S",
                "THD_T",
                "THD_H",
                "modified",
                "Frechet",
                "ICP RMS",
            ],
            [
                [
                    n,
                    str(d.get("points", d["detected"])),
                    f"{d['detection_rate'] * 100:.1f} %",
                    f(d, "thd_s"),
                    f(d, "thd_t"),
                    f(d, "thd_h"),
                    f(d, "modified_hausdorff"),
                    f(d, "frechet"),
                    f(d, "icp_rms"),
                ]
                for n, d in dynamic.items()
            ],
        )
    u = res["gt_uncertainty"]
    lines += [
        "## Ground-truth uncertainty",
        "",
        f"Expanded uncertainty (k = {u['k']['x']:.2f}): U = {u['U']['x'] * MM:.3f}, "
        f"{u['U']['y'] * MM:.3f}, {u['U']['z'] * MM:.3f} mm; U_3D = {u['U_3d'] * MM:.3f} mm. "
        "Differences of mean TRE below U_3D are "
        "not distinguishable by this GT:",
        "",
    ]
    lines += _table(
        ["pair", "difference of mean TRE, mm", "distinguishable"],
        [
            [
                " vs ".join(x["trackers"]),
                f"{x['difference'] * MM:.3f}",
                "yes" if x["distinguishable"] else "**no**",
            ]
            for x in res["comparisons"]["distinguishable_given_U3d"]
        ],
    )
    ref = _reference(meta)
    if ref:
        lines += [
            "## This run beside the paper",
            "",
            f"Paper values from `scenarios/{meta['reference']}.toml` "
            "(Tables 2-5 and the THD figures), mm and degrees.",
            "",
        ]
        rows = []
        for n, method in ref["methods"].items():
            if n not in trk:
                continue
            key = str(method)
            s = trk[n].get("static", {}).get("overall")
            d = trk[n].get("dynamic", {})

            def pv(table: str, k: str, key: str = key) -> object:
                return ref[table].get(k, {}).get(key)

            if s:
                rows += [
                    [n, "TRE (Table 3)", _ms(s["tre"]["norm"], MM), _paper(pv("table3", "tre"))],
                    [n, "TOE (Table 4)", _ms(s["toe"]["angle"], DEG), _paper(pv("table4", "toe"))],
                    [n, "TJM (Table 5)", _ms(s["tjm"]["norm"], MM), _paper(pv("table5", "tjm"))],
                    [n, "FLE (Table 2)", _ms(s["fle"], MM), _paper(pv("table2", "fle"))],
                    [n, "FRE (Table 2)", _ms(s["fre"], MM), _paper(pv("table2", "fre"))],
                ]
            if d:
                for k in ("thd_s", "thd_t", "thd_h"):
                    rows.append(
                        [
                            n,
                            k.upper(),
                            f"{d[k] * MM:.3f}" if d.get(k) is not None else "n/a",
                            _paper(pv("thd", k)),
                        ]
                    )
        lines += _table(["tracker", "metric", "this run", "paper"], rows)
    return "\n".join(lines) + "\n"


def write_report(run_dir: Path) -> tuple[Path, Path]:
    """Write ``figures/``, ``report.md`` and a self-contained ``report.html`` (figures embedded)."""
    from twin.figures import write_figures

    run_dir = Path(run_dir)
    figures = write_figures(run_dir)
    md = render_markdown(run_dir)
    if figures:
        md += (
            "\n## Figures\n\n" + "\n".join(f"![{f.stem}](figures/{f.name})" for f in figures) + "\n"
        )
    (run_dir / "report.md").write_text(md)
    body, table = [], []
    for line in md.splitlines() + [""]:
        if line.startswith("|"):
            if set(line.replace("|", "")) <= {"-"}:
                continue
            tag = "th" if not table else "td"
            cells = [c.strip() for c in line.strip("|").split("|")]
            table.append(
                "<tr>" + "".join(f"<{tag}>{html.escape(c)}</{tag}>" for c in cells) + "</tr>"
            )
            continue
        if table:
            body.append("<table>" + "".join(table) + "</table>")
            table = []
        if line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            body.append(f"<h{level}>{html.escape(line.lstrip('# '))}</h{level}>")
        elif line.startswith("![") and "](figures/" in line:
            name = line.split("](")[1].rstrip(")")
            data = base64.b64encode((run_dir / name).read_bytes()).decode()
            body.append(
                f"<p><img alt='{html.escape(name)}' src='data:image/png;base64,{data}'></p>"
            )
        elif line:
            body.append(f"<p>{html.escape(line)}</p>")
    style = (
        "body{font-family:sans-serif;max-width:70em;margin:auto}table{border-collapse:collapse}"
        "td,th{border:1px solid #bbb;padding:2px 6px;text-align:right}"
    )
    title = html.escape(run_dir.name)
    page = f"<!doctype html><meta charset='utf-8'><title>{title}</title><style>{style}</style>"
    (run_dir / "report.html").write_text(page + "\n".join(body))
    return run_dir / "report.md", run_dir / "report.html"
