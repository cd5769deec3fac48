"""``twin calibrate``: fit a realistic rig's magnitudes to a reference (the paper's
reference file, or a real run's folder) and write the fitted profile."""

from __future__ import annotations

import argparse
import shutil
import tempfile
from dataclasses import replace
from pathlib import Path

from twin.cli.common import (
    UsageError,
    add_executor_arguments,
    at_least,
    executor_unless_one,
    note,
    out_file,
)
from twin.output import write_text


def _reference(name: str):
    """A paper-format reference: a reference file's, or one made from a run folder."""
    from twin.config import read_toml
    from twin.report import paper
    from twin.results import Results
    from twin.scenario import find_scenario

    path = Path(name)
    if path.is_dir() or path.name == "results.json":
        results = Results.load(path if path.is_dir() else path.parent)
        configs = sorted({c for t in results.static().values() for c in t.configurations})
        return paper.reference_from_run(results.lookup, list(results.trackers), configs)
    raw = read_toml(find_scenario(name))
    if raw.get("kind") != "reference":
        raise UsageError(f"--reference {name}: not a reference file (kind = {raw.get('kind')!r})")
    return raw


def cmd_calibrate(args: argparse.Namespace) -> int:
    import tomli_w

    import twin.api
    from twin.bench.calibrate import (
        STATIC_MAGNITUDES,
        STATIC_METRICS,
        apply,
        fit,
        get,
        log_ratio_objective,
        parse_magnitudes,
        scenario_table,
        start_unit,
        static_pairs,
        values_at,
    )
    from twin.bench.plan import load_bench, tracker_config, validate
    from twin.config import ConfigError
    from twin.report import paper
    from twin.report.rigs import aggregate, lookup_of
    from twin.sim.rig import joint_limits

    if args.fit != "static":
        raise UsageError(
            f"--fit {args.fit}: only 'static' is offered (the dynamic THD is held out)"
        )
    for flag in ("rigs", "frames", "evaluations"):
        at_least(getattr(args, flag), 1, f"--{flag}")
    metrics = tuple(m.strip() for m in args.metrics.split(",") if m.strip())
    if not metrics or any(m not in STATIC_METRICS for m in metrics):
        raise UsageError(
            f"--metrics {args.metrics!r}: expected a comma list of {', '.join(STATIC_METRICS)}"
        )
    out = out_file(args.out, [args.scenario] if Path(args.scenario).is_file() else [])
    if out.exists() and not args.force:
        raise UsageError(f"--out {out} exists: choose a new file or pass --force")
    reference = _reference(args.reference)
    base = load_bench(args.scenario)
    if base.static is None:
        raise UsageError(
            f"--scenario {args.scenario}: a fit on the static tables needs a static phase"
        )
    names = {r.name for r in base.trackers}
    if args.magnitudes is None:  # the defaults, less the settings of trackers not run
        magnitudes = [
            m for m in STATIC_MAGNITUDES
            if m.path.split(".")[0] != "trackers" or m.path.split(".")[1] in names
        ]  # fmt: skip
    else:
        try:
            magnitudes = parse_magnitudes(args.magnitudes)
            for m in magnitudes:  # what the scenario cannot take fails now, not mid-fit
                for bound in (m.low, m.high):
                    moved = apply(base, {m.path: bound})
                    get(moved, m.path)
                    for run in moved.trackers:
                        tracker_config(run)
        except (ConfigError, ValueError) as e:
            raise UsageError(f"--magnitudes: {e}") from None
    validate(base, joint_limits())
    seeds = range(base.realism.rig_seed, base.realism.rig_seed + args.rigs)
    # the evaluations' units on the pool or Ray, the same frames as in this process
    executor = executor_unless_one(args)
    work = Path(tempfile.mkdtemp(prefix="twin-calibrate-"))

    def evaluate(candidate) -> float:
        short = replace(candidate, phases=("static",),
                        static=replace(candidate.static, frames=args.frames))  # fmt: skip
        here = work / f"eval-{len(list(work.iterdir())):03d}"
        runs = []
        for seed in seeds:
            run = here / f"rig-{seed:03d}"
            twin.api.run(replace(short, realism=short.realism.with_rig_seed(seed)), run,
                         executor=executor, report=False)  # fmt: skip
            runs.append(run)
        cells = paper.cells(reference, lookup_of(aggregate(runs)))
        shutil.rmtree(here)
        score = log_ratio_objective(static_pairs(cells, metrics))
        note(f"  evaluation {len(history) + 1}: objective {score:.4f}")
        history.append((score, cells))
        return score

    start = values_at(magnitudes, start_unit(base, magnitudes))
    for m in magnitudes:  # the fit starts inside the box: say where a start was moved
        value, box = get(base, m.path), f"[{m.low:.6g}, {m.high:.6g}]"
        if value != value:  # a tracker setting the scenario leaves at its default
            note(f"{m.path} is not set in the scenario: the fit starts from the middle of {box}")
        elif not m.low <= value <= m.high:
            note(f"{m.path} = {value:.6g} lies outside {box}: the fit starts from "
                 f"{start[m.path]:.6g}")  # fmt: skip
    history: list[tuple[float, list]] = []
    note(f"fitting {len(magnitudes)} magnitudes of {base.id} on {args.rigs} rigs x "
         f"{args.frames} frames per configuration")  # fmt: skip
    try:
        result = fit(base, magnitudes, evaluate, args.evaluations)
    finally:
        shutil.rmtree(work, ignore_errors=True)
        if executor is not None:
            executor.close()
    fitted = apply(base, result.values)
    fitted = replace(fitted, id=out.stem, description=f"{base.description} Fitted by twin "
                     f"calibrate to {args.reference} (static tables).")  # fmt: skip
    write_text(out, tomli_w.dumps(scenario_table(fitted)))
    print(f"objective (mean soft-L1 of the static cells' log ratios): "
          f"{result.start_objective:.4f} -> {result.objective:.4f} in {len(result.history)} "
          f"evaluations")  # fmt: skip
    for path, value in result.values.items():
        print(f"  {path} = {value:.6g} (was {get(base, path):.6g})")
    _print_residuals(min(history, key=lambda h: h[0])[1], metrics)
    print(f"wrote {out}")
    return 0


def _print_residuals(cells: list, metrics: tuple[str, ...]) -> None:
    """Every static norm of the best evaluation: reference, twin, their ratio; the
    cells the fit did not score marked so."""
    from twin.bench.calibrate import STATIC_METRICS

    print("residuals of the best evaluation (cell: reference, twin, twin/reference):")
    for c in cells:
        if c.metric in STATIC_METRICS and c.twin is not None:
            where = "overall" if c.overall else c.config
            ratio = c.twin / c.paper if c.paper else float("nan")
            mark = "  outside x2" if not 0.5 <= abs(ratio) <= 2 else ""
            mark += "" if c.metric in metrics else "  (not fitted)"
            print(f"  {c.metric.upper():4s} method {c.method} {where:8s} {c.paper:9.3f} "
                  f"{c.twin:9.3f} {ratio:7.2f}{mark}")  # fmt: skip


def add_parsers(sub: argparse._SubParsersAction) -> None:
    from twin.bench.calibrate import STATIC_DEFAULT

    p = sub.add_parser("calibrate", help="fit a realistic rig's magnitudes to a reference")
    p.add_argument(
        "--reference",
        required=True,
        help="a reference file (paper-reference-v2) or a run folder of a real rig",
    )
    p.add_argument("--out", required=True, help="the fitted profile (a bench scenario, TOML)")
    p.add_argument("--scenario", default="paper-rig", help="the profile to start from")
    p.add_argument("--fit", default="static", help="which tables to fit (static)")
    p.add_argument(
        "--metrics",
        default="tre,toe,fle,fre",
        help="the static norms the fit scores, per configuration and overall (comma list)",
    )
    p.add_argument(
        "--magnitudes",
        help="the magnitudes to fit, a comma list of realism.<source>.<key> or "
        "trackers.<name>.settings.<key> (a study's keys), each within its documented range "
        "or PATH=LOW:HIGH "
        "(default: " + ", ".join(STATIC_DEFAULT) + ")",
    )
    p.add_argument("--rigs", type=int, default=2, help="rig instances per evaluation")
    p.add_argument("--frames", type=int, default=5, help="frames per configuration")
    p.add_argument("--evaluations", type=int, default=20, help="at most this many evaluations")
    p.add_argument("--force", action="store_true", help="overwrite --out")
    add_executor_arguments(p, "each evaluation's units", one="1 runs them in this process")
    p.set_defaults(func=cmd_calibrate)
