"""``twin calibrate``: fit a realistic rig's magnitudes to a reference (the paper's
reference file, or a real run's folder) and write the fitted profile."""

from __future__ import annotations

import argparse
from pathlib import Path

from twin.cli.common import (
    UsageError,
    add_executor_arguments,
    at_least,
    executor_unless_one,
    note,
    out_file,
)


def cmd_calibrate(args: argparse.Namespace) -> int:
    import twin.api
    from twin.bench.calibrate import get

    if args.fit != "static":
        raise UsageError(
            f"--fit {args.fit}: only 'static' is offered (the dynamic THD is held out)"
        )
    metrics = tuple(m.strip() for m in args.metrics.split(",") if m.strip())
    out = out_file(args.out, [args.scenario] if Path(args.scenario).is_file() else [])
    for flag in ("rigs", "frames", "evaluations"):
        at_least(getattr(args, flag), 1, f"--{flag}")
    # the evaluations' units on the pool or Ray, the same frames as in this process
    executor = executor_unless_one(args)
    try:
        done = twin.api.calibrate(
            args.reference, out, scenario=args.scenario, metrics=metrics,
            magnitudes=args.magnitudes, rigs=args.rigs, frames=args.frames,
            evaluations=args.evaluations, force=args.force, executor=executor, note=note,
        )  # fmt: skip
    finally:
        if executor is not None:
            executor.close()
    result = done.fit
    print(f"objective (mean soft-L1 of the static cells' log ratios): "
          f"{result.start_objective:.4f} -> {result.objective:.4f} in {len(result.history)} "
          f"evaluations")  # fmt: skip
    for path, value in result.values.items():
        print(f"  {path} = {value:.6g} (was {get(done.base, path):.6g})")
    _print_residuals(done.best_cells, metrics)
    print(f"wrote {done.profile}")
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
