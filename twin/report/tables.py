"""The report's tables, one function per table of the paper (Tables 2-5), plus
the run summary, the THD table, the statistics, the GT uncertainty and the
paper's values beside the run's.  Each returns Markdown lines; millimetres
and degrees are converted here, at the edge.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from twin.results import Results, StaticResults, Summary
from twin.run_folder import RunInfo
from twin.units import DEG, MM

Lines = list[str]


def _ms(d: Summary | None, scale: float) -> str:
    """'mean ± SD' of a summary, or the reason it is missing."""
    if not d or d.get("mean") is None:
        reason = d.get("reason") if d else None
        if reason == "not measured by this method":
            return "-"
        return "n/a" + (f" ({reason})" if reason else "")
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


def offset_text(offset_s: float) -> str:
    """A clock offset as a reader takes it in: ms within 10 s, else s (an epoch log's
    offset is 1.7e9 s, unreadable as 1734500000000.0 ms)."""
    return f"{offset_s * 1e3:+.1f} ms" if abs(offset_s) < 10 else f"{offset_s:+.3f} s"


def _num(v: float | None, scale: float) -> str:
    """A scaled number to 3 decimals, or n/a."""
    return "n/a" if v is None else f"{v * scale:.3f}"


def _overall_rows(
    static: dict[str, StaticResults], cells: Callable[[dict], list[str]]
) -> list[list[str]]:
    """One row per tracker over its configurations: [tracker, *cells(d)]."""
    return [[n, *cells(s.overall)] for n, s in static.items()]


def _per_configuration(
    static: dict[str, StaticResults], value: Callable[[dict], str], what: str,
    paper: PaperValue | None = None, cell: tuple[str, str] | None = None,
) -> Lines:  # fmt: skip
    """``what`` per tracker (a row) and configuration (a column), the paper's mean in
    brackets where ``cell`` (its table and metric) is given; a tracker that measures
    none of it is named once, not drawn as a row of dashes."""
    configs = list(dict.fromkeys(c for s in static.values() for c in s.configurations))
    rows, unmeasured = [], []
    for n, s in static.items():
        cells = []
        for c in configs:
            d = s.configurations.get(c)
            v = value(d) if d else "n/a"
            p = paper(n, *cell, c) if paper and cell else ""
            cells.append(f"{v} ({p.split(' ±')[0]})" if p and v != "-" else v)
        if all(x == "-" for x in cells):
            unmeasured.append(n)
        else:
            rows.append([n, *cells])
    if not rows:
        return []
    lines = [f"{what} per configuration" + (" (the paper's mean)" if paper and cell else "")
             + ":", ""]  # fmt: skip
    lines += table(["tracker", *configs], rows)
    return lines + ([f"Not measured by {', '.join(unmeasured)}.", ""] if unmeasured else [])


#: The paper's value of a cell: (tracker, table, metric, config) -> "mean ± SD" or "".
PaperValue = Callable[[str, str, str, str], str]


def paper_values(reference: dict) -> PaperValue:
    """The paper's cells of a reference file (``scenarios/paper-reference-v2.toml``)."""
    methods = {name: str(m) for name, m in reference.get("methods", {}).items()}

    def value(tracker: str, tab: str, metric: str, config: str) -> str:
        if tracker not in methods:
            return ""
        v = reference.get(tab, {}).get(metric, {}).get(methods[tracker], {}).get(config)
        return "" if v is None else _paper(v)

    return value


def _with_paper(
    rows: list[list[str]], paper: PaperValue | None, cells: list[tuple[str, str, int]]
) -> list[list[str]]:
    """``rows`` ([tracker, ...], each over its configurations) with the paper's overall
    value of each (table, metric) inserted after column index of ``cells``; unchanged
    without a reference."""
    if paper is None:
        return rows
    out = []
    for r in rows:
        r = list(r)
        for tab, metric, after in sorted(cells, key=lambda c: -c[2]):
            r.insert(after + 1, paper(r[0], tab, metric, "all") or "-")
        out.append(r)
    return out


def _paper_header(header: list[str], paper: PaperValue | None, cells: list[tuple[str, int]]):
    if paper is None:
        return header
    header = list(header)
    for label, after in sorted(cells, key=lambda c: -c[1]):
        header.insert(after + 1, label)
    return header


def table(header: list[str], rows: list[list[str]]) -> Lines:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return out + [""]


def _path_traced(render: dict) -> str:
    """The line naming the physically based renderer of a run that used it."""
    if render.get("engine") != "pbr":
        return ""
    phases = " and ".join(render.get("pbr_phases", ()))
    build = f"Mitsuba {render.get('mitsuba', '?')} ({render.get('variant', '?')})"
    denoised = f", denoised (OIDN {render['oidn']})" if render.get("denoise") else ""
    return (f"The {phases} phase's colour and IR light path traced by {build}: "
            f"{render.get('samples')} samples a pixel, {render.get('bounces')} bounces"
            f"{denoised}.")  # fmt: skip


def run_summary(meta: RunInfo, results: Results) -> Lines:
    """Title, provenance, the rig, and detection per tracker."""
    if meta.score:  # a scored log: its own title; the timings were the source run's
        return [f"# Scored log: {meta.score.get('pose_log', '?')}", "", meta.description, "",
                f"Scenario {meta.scenario}, seed {meta.seed}, backend {meta.backend}.", "",
                f"Camera: {meta.camera_device or meta.camera} (`{meta.camera}`).", ""]  # fmt: skip
    lines = [f"# Benchmark run: {meta.scenario}", "", meta.description, ""]
    rtf = meta.real_time_factor
    lines += [
        f"Seed {meta.seed}, backend {meta.backend}, status {meta.status}, "
        f"started {meta.start}, git {meta.git[:10]}.",
        f"Protocol {meta.protocol_s:.1f} s at the cameras' frame rates in "
        f"{meta.wall_s:.1f} s of wall time: real-time factor "
        f"{rtf:.3f}."
        if rtf
        else "",
        f"Rendered with {meta.backend_info['renderer']} (OpenGL {meta.backend_info['gl_version']})."
        if meta.backend == "sim" and meta.backend_info.get("renderer")
        else "",
        _path_traced(meta.render) if meta.backend == "sim" and meta.render else "",
        "",
    ]
    device = meta.camera_device or "a camera no longer registered"
    lines += [f"Camera: {device} (`{meta.camera}`).", ""]
    filtered = {n: e.filter for n, e in meta.trackers.items() if e.filter}
    if filtered:
        lines += ["Poses filtered (one-euro; cutoff at rest, then Hz per m/s and per rad/s): "
                  + "; ".join(f"`{n}` {f['min_cutoff_hz']:g} Hz + {f['beta_per_m']:g} Hz/(m/s), "
                              f"{f['beta_per_rad']:g} Hz/(rad/s)" for n, f in filtered.items())
                  + ". The dynamic table gives each one's lag.", ""]  # fmt: skip
    hw = meta.backend_info
    if meta.backend == "hardware" and hw and hw.get("camera_kind") == "twin":
        loop = hw.get("loop")
        lines += [
            f"Rig: the firmware ({hw.get('arm') or '?'}) on a simulated board "
            f"({hw.get('board')}), and the twin's frames of what its pins executed: "
            f"{hw.get('frames_delivered', 0)} framesets, {hw.get('frames_dropped', 0)} dropped "
            "(frames the host rendered too late for the board's clock); GT the twin's, of the "
            "executed motion."
            + (
                f" The loop ran {loop['executed_s']:.2f} s of its {loop['programmed_s']:.2f} s "
                f"programmed; its executed tooltip path is THD_S {loop['thd_s_mm']:.2f} mm, "
                f"THD_H {loop['thd_h_mm']:.2f} mm from the programmed one."
                if loop
                else ""
            ),
            "",
        ]
    elif meta.backend == "hardware" and hw:
        lines += [
            f"Rig: arm on {hw['port']} ({hw.get('arm') or '?'}), camera {hw['camera']} "
            f"({hw['camera_kind']}): {hw.get('frames_delivered', 0)} framesets, "
            f"{hw.get('frames_dropped', 0)} dropped; GT from {hw.get('gt_file') or 'none'} "
            "(static configurations; none in the dynamic phase).",
            "",
        ]
    rows = []
    for n, r in results.trackers.items():
        s, d = r.static, r.dynamic
        rows.append(
            [
                n,
                r.tool,
                r.stream,
                str(s.overall.get("frames", "-")) if s else "-",
                f"{s.overall['detection_rate'] * 100:.1f} %" if s else "-",
                str(d.frames) if d else "-",
                f"{d.detection_rate * 100:.1f} %" if d else "-",
                "-" if r.track_ms_median is None else f"{r.track_ms_median:.1f}",
            ]
        )
    header = ["tracker", "tool", "stream", "static frames", "static detection"]
    header += ["dynamic frames", "dynamic detection", "median track ms"]
    return lines + table(header, rows)


def rig_as_built(meta: RunInfo, seeds: Sequence[int] | None = None) -> Lines:
    """The twin's error sources of the run (its ``[realism]`` table): the magnitudes of
    each source switched on, the rig instance they were drawn for (or ``seeds``, those
    of a run over several), and those off."""
    realism = meta.realism or {}
    if meta.backend != "sim":
        return []
    sources = {k: v for k, v in realism.items() if isinstance(v, dict)}
    on = {k: v for k, v in sources.items() if v.get("enabled")}
    lines = ["## The rig as built", ""]
    if not on:
        return lines + ["No error source of `[realism]` is on: the rig is exactly its CAD.", ""]

    def value(v: object) -> str:
        return ", ".join(f"{x:g}" for x in v) if isinstance(v, list) else f"{v:g}"

    rows = [
        [name, "; ".join(f"{k} = {value(v)}" for k, v in table.items() if k != "enabled")]
        for name, table in on.items()
    ]
    drawn = (
        f"Rig instances `rig_seed = {seeds[0]}` to `{seeds[-1]}`: one draw each"
        if seeds
        else f"Rig instance `rig_seed = {realism.get('rig_seed')}`: one draw"
    )
    lines += [
        f"{drawn} of every static error of the sources below (docs/scenarios.md gives "
        "each magnitude's range and source). SI units (m, rad, s) unless the key names px "
        "or deg.",
        "",
    ]
    lines += ["| source | magnitudes |", "|---|:---|"]  # text: left-aligned
    lines += [f"| {name} | {text} |" for name, text in rows] + [""]
    off = sorted(set(sources) - set(on))
    return lines + ([f"Off: {', '.join(off)}.", ""] if off else [])


def table2_fle_fre(static: dict[str, StaticResults], paper: PaperValue | None = None) -> Lines:
    """Table 2: FLE and FRE per configuration (the paper's beside, given a reference)."""
    lines = [
        "## FLE and FRE (Table 2), mm",
        "",
        "FRE is a fit diagnostic, not an accuracy figure: it does not predict TRE "
        "(Fitzpatrick 2009). PnP methods report the reprojection RMS (px) instead. "
        "FLE px is the image-space FLE: the detected minus the projected true centre. "
        "A dash: not measured by this method.",
        "",
    ]
    rows = _overall_rows(
        static,
        lambda d: [_ms(d["fle"], MM), _ms(d.get("fle_px"), 1.0), _ms(d["fre"], MM),
                   _ms(d["reprojection"], 1.0)],
    )  # fmt: skip
    rows = _with_paper(rows, paper, [("table2", "fle", 1), ("table2", "fre", 3)])
    header = ["tracker", "FLE", "FLE px", "FRE", "reprojection px"]
    lines += table(_paper_header(header, paper, [("paper FLE", 1), ("paper FRE", 3)]), rows)
    return lines + _per_configuration(static, lambda d: _ms(d["fle"], MM), "FLE (mm)", paper,
                                      ("table2", "fle"))  # fmt: skip


def table3_tre(static: dict[str, StaticResults], paper: PaperValue | None = None) -> Lines:
    """Table 3: TRE at the tooltip, signed components and norm; then measured
    against predicted TRE."""
    lines = [
        "## TRE at the tooltip (Table 3), mm",
        "",
        "Signed components: mean (bias) ± SD (spread). The norm column is the mean of the "
        "per-frame norms, not the norm of the mean.",
        "",
    ]
    rows = _overall_rows(
        static,
        lambda d: [*(_ms(d["tre"][a], MM) for a in ("x", "y", "z", "norm")),
                   _num(d["tre"]["norm"].get("rms"), MM)],
    )  # fmt: skip
    rows = _with_paper(rows, paper, [("table3", "tre", 4)])
    header = ["tracker", "TRE_x", "TRE_y", "TRE_z", "TRE", "RMS"]
    lines += table(_paper_header(header, paper, [("paper TRE", 4)]), rows)
    lines += _per_configuration(static, lambda d: _ms(d["tre"]["norm"], MM), "TRE (mm)", paper,
                                ("table3", "tre"))  # fmt: skip
    lines += [
        "Measured against predicted TRE (Fitzpatrick, West and Maurer 1998, eq. 46, "
        "from the measured FLE):",
        "",
    ]
    rows = []
    for n, s in static.items():
        predicted = s.overall["predicted_tre"]
        rows.append(
            [
                n,
                _num(s.overall["tre"]["norm"].get("rms"), MM),
                _num(predicted["value"], MM)
                if predicted["value"] is not None
                else f"n/a ({predicted['reason']})",
            ]
        )
    return lines + table(["tracker", "measured TRE RMS", "predicted TRE RMS"], rows)


def table4_toe(static: dict[str, StaticResults], paper: PaperValue | None = None) -> Lines:
    """Table 4: TOE, rotation-vector components and geodesic angle."""
    rows = _overall_rows(
        static, lambda d: [_ms(d["toe"][a], DEG) for a in ("x", "y", "z", "angle")]
    )
    rows = _with_paper(rows, paper, [("table4", "toe", 4)])
    header = _paper_header(["tracker", "TOE_x", "TOE_y", "TOE_z", "TOE"], paper,
                           [("paper TOE", 4)])  # fmt: skip
    lines = ["## TOE (Table 4), degrees", ""] + table(header, rows)
    return lines + _per_configuration(static, lambda d: _ms(d["toe"]["angle"], DEG),
                                      "TOE (degrees)", paper, ("table4", "toe"))  # fmt: skip


def table5_tjm(static: dict[str, StaticResults], paper: PaperValue | None = None) -> Lines:
    """Table 5: tip jitter over configurations, then per configuration."""
    lines = [
        "## TJM (Table 5), mm",
        "",
        "SD of the tip per axis (ddof 1) and its norm in each configuration: the mean ± SD "
        "over configurations, then the norm per configuration (its range and 95th "
        "percentile of the distance from the mean tip: metrics.csv)."
        + (
            " The paper's TJM is a +-3 sigma band (docs/metrics.md): 6 x TJM sits beside it."
            if paper
            else ""
        ),
        "",
    ]
    rows = []
    for n, s in static.items():
        o = s.overall["tjm"]
        rows.append([n, *(_ms(o[a], MM) for a in ("x", "y", "z", "norm"))]
                    + ([_ms(o["norm"], 6 * MM)] if paper else []))  # fmt: skip
    rows = _with_paper(rows, paper, [("table5", "tjm", 5)])
    header = ["tracker", "TJM_x", "TJM_y", "TJM_z", "TJM"] + (["6 x TJM"] if paper else [])
    lines += table(_paper_header(header, paper, [("paper TJM (6 sigma)", 5)]), rows)
    return lines + _per_configuration(static, lambda d: _num(d["tjm"]["norm"], MM), "TJM (mm)")


def statistics(static: dict[str, StaticResults], comparisons: dict) -> Lines:
    """Kruskal-Wallis across configurations and the pairwise tests, with their units."""
    lines = [
        "## Statistics",
        "",
        "Kruskal-Wallis across configurations (unit: frame; frames within a "
        "configuration are autocorrelated, so p-values overstate the evidence):",
        "",
    ]
    rows = []
    for n, s in static.items():
        row = [n]
        for k in ("kruskal_tre", "kruskal_toe"):
            test = s.overall[k]
            stat, p = test["statistic"], test["p"]
            row += ["n/a" if stat is None else f"{stat:.1f}",
                    "n/a" if p is None else f"{p:.2e} {test['stars']}".strip()]  # fmt: skip
        rows.append(row)
    lines += table(["tracker", "TRE: H", "TRE: p", "TOE: H", "TOE: p"], rows)
    for unit, tests in comparisons["tre_norm"].items():
        if not tests:  # one tracker, or one configuration: no pair to test
            continue
        lines += _pairwise(unit, tests)
    return lines


def _pairwise(unit: str, tests: list[dict]) -> Lines:
    """The pairwise tests of one unit as a matrix: a row per tracker, a column per
    later one, each cell the Holm-adjusted stars of every test (Welch's t / Mann-Whitney U)."""
    names = list(dict.fromkeys(g for t in tests for g in t["groups"]))
    kinds = list(dict.fromkeys(t["test"] for t in tests))
    stars = {(*t["groups"], t["test"]): t["stars"] or "n/a" for t in tests}
    rows = [
        [a, *(" / ".join(stars.get((a, b, k), "") for k in kinds) if j > i else ""
              for j, b in enumerate(names[1:], 1))]
        for i, a in enumerate(names[:-1])
    ]  # fmt: skip
    n = "/".join(map(str, tests[0]["n"]))
    lines = [f"Pairwise on the TRE norm, unit {unit} ({n} per pair), Holm-adjusted within each "
             f"test: {' / '.join(kinds)} (ns: p >= 0.05; the p-values are results.json's "
             "`comparisons`):", ""]  # fmt: skip
    return lines + table(["", *names[1:]], rows)


def dynamic_thd(dynamic: dict) -> Lines:
    """The dynamic test: detection and THD (paper, Fig. 12 and text)."""
    lines = [
        "## Dynamic test: THD, mm",
        "",
        "THD_S: the worst tracked point's distance from the programmed path (accuracy); THD_T: "
        "the worst gap along the path (coverage); after rigid ICP of the path to the "
        "tracked points. A maximum has no t interval: the 95 % one given is where another "
        "run with this run's noise would put THD_H (docs/metrics.md).",
        "",
    ]
    keys = ("thd_s", "thd_t", "thd_h", "modified_hausdorff", "frechet", "icp_rms")

    def rerun(d: dict) -> str:  # where another run of the rig would put THD_H
        lo_hi = (d.get("thd_ci95") or {}).get("thd_h")
        if not lo_hi:
            return "-"
        text = f"{_num(lo_hi[0], MM)} to {_num(lo_hi[1], MM)}"
        h = d.get("thd_h")
        if h is not None and None not in lo_hi and not lo_hi[0] <= h <= lo_hi[1]:
            text += " (**THD_H outside it**: this run's worst point is not where a re-run puts it)"
        return text

    rows = [
        [n, str(d.get("points", d["detected"])), f"{d['detection_rate'] * 100:.1f} %",
         *(_num(d.get(k), MM) for k in keys[:3]), rerun(d), *(_num(d.get(k), MM) for k in keys[3:])]
        for n, d in dynamic.items()
    ]  # fmt: skip
    header = ["tracker", "points", "detection", "THD_S", "THD_T", "THD_H", "THD_H 95 % of a re-run",
              "modified"]  # fmt: skip
    lines += table(header + ["Frechet", "ICP RMS"], rows)
    moving = {n: d for n, d in dynamic.items() if d.get("tre")}
    if moving:
        lines += ["", "Per frame against the twin's exact GT in motion (mean +- SD over the "
                  "tracked frames; the norm row is the mean of the norms; lag: how late the "
                  "tracked tip is against the true one, a filter's delay):", ""]  # fmt: skip
        rows = [
            [n, *(_ms(d["tre"][a], MM) for a in ("x", "y", "z", "norm")),
             _ms(d["toe"]["angle"], DEG),
             "n/a" if d.get("lag") is None else f"{d['lag'] * 1e3:.0f}"]
            for n, d in moving.items()
        ]  # fmt: skip
        lines += table(["tracker", "TRE_x mm", "TRE_y mm", "TRE_z mm", "TRE mm", "TOE deg",
                        "lag ms"], rows)  # fmt: skip
    return lines


def gt_uncertainty(results: Results) -> Lines:
    """The GT's expanded uncertainty (paper, Table 1) and which differences it resolves."""
    u = results.gt_uncertainty
    lines = [
        "## Ground-truth uncertainty",
        "",
        f"Expanded uncertainty (k = {u['k']['x']:.2f}): U = {u['U']['x'] * MM:.3f}, "
        f"{u['U']['y'] * MM:.3f}, {u['U']['z'] * MM:.3f} mm; U_3D = {u['U_3d'] * MM:.3f} mm. "
        "Differences of mean TRE below U_3D are "
        "not distinguishable by this GT:",
        "",
    ]
    rows = [
        [
            " vs ".join(x["trackers"]),
            "-" if x["difference"] is None else f"{x['difference'] * MM:.3f}",
            "-" if x["distinguishable"] is None else "yes" if x["distinguishable"] else "**no**",
        ]
        for x in results.comparisons["distinguishable_given_U3d"]
    ]
    return lines + table(["pair", "difference of mean TRE, mm", "distinguishable"], rows)


def beside_paper(results: Results, reference: dict, reference_name: str) -> Lines:
    """The run's overall figures beside the paper's (Tables 2-5 and the THD figures)."""
    lines = [
        "## This run beside the paper",
        "",
        f"Paper values from `scenarios/{reference_name}.toml` "
        "(Tables 2-5 and the THD figures), mm and degrees.",
        "",
    ]
    rows = []
    for n, method in reference["methods"].items():
        if n not in results.trackers:
            continue
        key = str(method)
        t = results.trackers[n]

        def pv(tab: str, k: str, key: str = key) -> object:
            return reference[tab].get(k, {}).get(key)

        if t.static:
            s = t.static.overall
            rows += [
                [n, "TRE (Table 3)", _ms(s["tre"]["norm"], MM), _paper(pv("table3", "tre"))],
                [n, "TOE (Table 4)", _ms(s["toe"]["angle"], DEG), _paper(pv("table4", "toe"))],
                [n, "TJM (Table 5)", _ms(s["tjm"]["norm"], MM), _paper(pv("table5", "tjm"))],
                [n, "FLE (Table 2)", _ms(s["fle"], MM), _paper(pv("table2", "fle"))],
                [n, "FRE (Table 2)", _ms(s["fre"], MM), _paper(pv("table2", "fre"))],
            ]
        if t.dynamic:
            for k in ("thd_s", "thd_t", "thd_h"):
                rows.append([n, k.upper(), _num(t.dynamic.get(k), MM), _paper(pv("thd", k))])
    return lines + table(["tracker", "metric", "this run", "paper"], rows)


def scored_log(info: dict) -> Lines:
    """A scored run's first section: the log, its format, the clock offset and its
    evidence, the alignment and its RMS, and what was not matched (run.json's score)."""
    lines = ["## The scored log", ""]
    lines.append(f"`{info.get('pose_log', '?')}` (format `{info.get('format', '?')}`), scored "
                 f"against the GT of `{info.get('tracker_gt', '?')}` in "
                 f"`{info.get('scored_from', '?')}`.")  # fmt: skip
    offset, how = info.get("clock_offset_s", 0.0), info.get("clock_offset_from", "none")
    corr = info.get("speed_correlation") or {}
    if how == "found":
        clock = (f"Clock offset {offset_text(offset)}, found by the tooltip speed's "
                 f"cross-correlation (peak {corr.get('peak', float('nan')):.2f}, the next "
                 f"peak {corr.get('second_peak', float('nan')):.2f}).")  # fmt: skip
    elif how == "given":
        clock = f"Clock offset {offset_text(offset)}, as given (--t-offset)."
    else:
        clock = "No clock offset: the log's times are the run's."
    lines += ["", clock]
    if info.get("registration") == "given":
        lines += ["", "Registered to the lens frame by the given T_L_log (--registration): a "
                  "constant error of the tracker stays in the TRE below."]  # fmt: skip
    elif info.get("aligned_on"):
        lines += ["", f"Aligned to the lens frame by a rigid fit on `{info['aligned_on']}` "
                  f"({info.get('aligned_frames')} frames, RMS {info['align_rms_m'] * MM:.3f} mm), "
                  "which the figures below leave out: an error of the tracker outside that "
                  "part stays in the TRE."]  # fmt: skip
    elif info.get("T_L_log") is not None:
        lines += ["", f"Aligned to the lens frame by a rigid fit (RMS "
                  f"{info['align_rms_m'] * MM:.3f} mm). The alignment absorbs any constant "
                  "error of the tracker along with the change of frame: the TRE below is what "
                  "remains after the best rigid registration, not the absolute error."]  # fmt: skip
    frames, in_time, matched = info.get("frames"), info.get("in_time"), info.get("matched")
    if frames:
        lines += ["", f"{in_time if in_time is not None else matched} of {frames} frames have "
                  f"a logged pose within {info.get('tolerance_s', 0) * 1e3:.0f} ms; "
                  f"{matched} with a pose (the rest logged as lost or not logged), left "
                  "out of the error figures."]  # fmt: skip
    return lines + [""]
