"""A realistic rig's magnitudes fitted from Python to a paper-format reference
(``twin calibrate``): each evaluation plans and runs the candidate profile on a few
rig instances and reads its cells through ``twin/report``."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

from twin.api.benchmark import run
from twin.bench_scenario import BenchScenario
from twin.errors import UsageError
from twin.results import Results

if TYPE_CHECKING:
    from twin.bench.calibrate import Fit


class Calibration(NamedTuple):
    """What a fit wrote: the fitted profile (a bench scenario file), the fit (start and
    final objective, the fitted values, each evaluation's objective), the profile it
    started from, and the paper-format cells of its best evaluation."""

    profile: Path
    fit: Fit
    base: BenchScenario
    best_cells: list


def calibration_reference(name: str | Path) -> dict:
    """A paper-format reference: a reference file's (``paper-reference-v2``), or one
    made from a run folder of a real rig (its results.json)."""
    from twin.config import read_toml
    from twin.report import paper
    from twin.scenario import find_scenario

    path = Path(name)
    if path.is_dir() or path.name == "results.json":
        found = Results.load(path if path.is_dir() else path.parent)
        configs = sorted({c for t in found.static().values() for c in t.configurations})
        return paper.reference_from_run(found.lookup, list(found.trackers), configs)
    raw = read_toml(find_scenario(str(name)))
    if raw.get("kind") != "reference":
        raise UsageError(f"--reference {name}: not a reference file (kind = {raw.get('kind')!r})")
    return raw


def calibrate(
    reference: str | Path,
    out: str | Path,
    *,
    scenario: str | Path = "paper-rig",
    metrics: Sequence[str] = ("tre", "toe", "fle", "fre"),
    magnitudes: str | None = None,
    rigs: int = 2,
    frames: int = 5,
    evaluations: int = 20,
    force: bool = False,
    executor=None,
    note: Callable[[str], None] = lambda _: None,
) -> Calibration:
    """Fit a realistic rig's magnitudes to a reference on the static tables and write
    the fitted profile (a bench scenario, TOML).

    Parameters
    ----------
    reference : str or Path
        A reference file (``paper-reference-v2``) or a real run's folder.
    out : str or Path
        The fitted profile's file.
    scenario : str or Path
        The realistic scenario each evaluation runs.
    metrics : sequence of str
        The static norms scored.
    magnitudes : str, optional
        A comma list of ``realism.<source>.<key>`` or ``trackers.<name>.settings.<key>``,
        each within its documented range, or ``PATH=LOW:HIGH`` (default the documented
        set, less the settings of trackers not run).
    rigs : int
        Rig instances per evaluation.
    frames : int
        Frames per configuration per evaluation.
    evaluations : int
        Evaluations of the objective.
    force : bool
        Write over an existing ``out``.
    executor : Executor, optional
        Runs each evaluation's units (default: in this process).
    note : callable
        Hears each evaluation's objective, a line of text.

    Returns
    -------
    Calibration
        The fitted profile, the fit (start and end) and its record.
    """
    import shutil
    import tempfile

    from twin.api.benchmark import plan
    from twin.bench.calibrate import (
        STATIC_MAGNITUDES,
        STATIC_METRICS,
        apply,
        fit,
        get,
        log_ratio_objective,
        parse_magnitudes,
        start_unit,
        static_pairs,
        values_at,
        write_profile,
    )
    from twin.bench.plan import tracker_config
    from twin.config import ConfigError
    from twin.output import out_file
    from twin.report import paper
    from twin.report.rigs import aggregate, lookup_of

    for name, value in (("rigs", rigs), ("frames", frames), ("evaluations", evaluations)):
        if value < 1:
            raise UsageError(f"--{name} {value}: expected an integer >= 1")
    if not metrics or any(m not in STATIC_METRICS for m in metrics):
        raise UsageError(f"--metrics {','.join(metrics)!r}: expected a comma list of "
                         f"{', '.join(STATIC_METRICS)}")  # fmt: skip
    out = out_file(out, [Path(scenario)] if Path(scenario).is_file() else [])
    if out.exists() and not force:
        raise UsageError(f"--out {out} exists: choose a new file or pass --force")
    ref = calibration_reference(reference)
    base = plan(scenario).scenario  # read, bound and checked against the arm, once
    if base.static is None:
        raise UsageError(f"--scenario {scenario}: a fit on the static tables needs a static phase")
    names = {r.name for r in base.trackers}
    if magnitudes is None:  # the defaults, less the settings of trackers not run
        chosen = [
            m for m in STATIC_MAGNITUDES
            if m.path.split(".")[0] != "trackers" or m.path.split(".")[1] in names
        ]  # fmt: skip
    else:
        try:
            chosen = parse_magnitudes(magnitudes)
            for m in chosen:  # what the scenario cannot take fails now, not mid-fit
                for bound in (m.low, m.high):
                    moved = apply(base, {m.path: bound})
                    get(moved, m.path)
                    for run_entry in moved.trackers:
                        tracker_config(run_entry)
        except (ConfigError, ValueError) as e:
            raise UsageError(f"--magnitudes: {e}") from None
    seeds = range(base.realism.rig_seed, base.realism.rig_seed + rigs)
    work = Path(tempfile.mkdtemp(prefix="twin-calibrate-"))
    history: list[tuple[float, list]] = []

    def evaluate(candidate: BenchScenario) -> float:
        short = replace(candidate, phases=("static",),
                        static=replace(candidate.static, frames=frames))  # fmt: skip
        here = work / f"eval-{len(history):03d}"
        runs = []
        for seed in seeds:
            folder = here / f"rig-{seed:03d}"
            rig = plan(replace(short, realism=short.realism.with_rig_seed(seed)))
            run(rig, folder, executor=executor, report=False)
            runs.append(folder)
        cells = paper.cells(ref, lookup_of(aggregate(runs)))
        shutil.rmtree(here)
        score = log_ratio_objective(static_pairs(cells, tuple(metrics)))
        history.append((score, cells))
        note(f"  evaluation {len(history)}: objective {score:.4f}")
        return score

    start = values_at(chosen, start_unit(base, chosen))
    for m in chosen:  # the fit starts inside the box: say where a start was moved
        value, box = get(base, m.path), f"[{m.low:.6g}, {m.high:.6g}]"
        if value != value:  # a tracker setting the scenario leaves at its default
            note(f"{m.path} is not set in the scenario: the fit starts from the middle of {box}")
        elif not m.low <= value <= m.high:
            note(f"{m.path} = {value:.6g} lies outside {box}: the fit starts from "
                 f"{start[m.path]:.6g}")  # fmt: skip
    note(f"fitting {len(chosen)} magnitudes of {base.id} on {rigs} rigs x {frames} frames "
         "per configuration")  # fmt: skip
    try:
        result = fit(base, chosen, evaluate, evaluations)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    fitted = apply(base, result.values)
    fitted = replace(fitted, id=out.stem, description=f"{base.description} Fitted by twin "
                     f"calibrate to {reference} (static tables).")  # fmt: skip
    write_profile(fitted, out)
    return Calibration(out, result, base, min(history, key=lambda h: h[0])[1])
