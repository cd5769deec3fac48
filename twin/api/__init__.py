"""The twin from Python: what ``twin bench`` and ``twin report`` do, as functions
that the command line, a notebook or a study's unit call alike.

    import twin.api

    results = twin.api.bench("quick", out="runs/quick", trackers=["ir-pnp"])
    tre = results.static()["ir-pnp"].overall["tre"]["norm"]["mean"]  # m

Every function raises `twin.errors.TwinError` (one line naming the value
and what would be right) for what it cannot do as asked, before anything is
written; results are in SI units (m, rad, s).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from twin.bench_scenario import BenchScenario
from twin.errors import TwinError, UsageError
from twin.results import Results

if TYPE_CHECKING:  # the plan brings the trackers and the twin's arm: not at import
    from twin.bench.plan import RunPlan

#: ``progress(label, frames done, frames in all, frames/s)``, as the runner calls it.
Progress = Callable[[str, int, int, float], None]


def load(
    scenario: str | Path | BenchScenario = "paper",
    trackers: Sequence[str] | None = None,
    seed: int | None = None,
) -> RunPlan:
    """A scenario's run plan on the twin: the scenario read (a shipped id, a family
    name or a file; its lineage resolved), ``trackers`` picked (the scenario's own
    with their settings, any other registered one with its defaults), ``seed``
    applied, its trackers built and grouped into captures, and every unit checked
    against the twin's arm and the camera's modes."""
    from twin.bench.plan import load_bench, make_plan, resolve_all, select_trackers
    from twin.sim.rig import joint_limits

    if isinstance(scenario, BenchScenario):
        s = resolve_all(scenario)
    else:
        s = load_bench(str(scenario))
    s = select_trackers(s, list(trackers) if trackers else None)
    if seed is not None:
        if not 0 <= seed < 2**63:
            raise UsageError(f"seed = {seed}: expected an integer >= 0")
        s = replace(s, seed=seed)
    return make_plan(s, joint_limits())


def run(
    plan: RunPlan | BenchScenario,
    out: str | Path,
    *,
    progress: Progress | None = None,
    resume: bool = False,
    source: dict | None = None,
    backend=None,
    observers: Sequence = (),
    executor=None,
) -> dict:
    """Run a plan (or a loaded scenario, planned on the backend's arm) into the run
    folder ``out`` (made by the caller), then write its ``results.json`` and report;
    returns run.json's metadata.

    ``backend`` defaults to the twin; ``executor`` runs the twin's units on a pool
    or Ray. If the run stops (Ctrl-C, or the real rig fails mid-run) what was
    recorded is analysed and reported before the exception goes on."""
    from twin.bench.runner import run_bench
    from twin.report.analysis import analyse
    from twin.report.document import write_report
    from twin.run_folder import ResumeError

    out = Path(out)
    try:
        meta = run_bench(plan, out, progress, resume=resume, source=source,
                         backend=backend, observers=observers, executor=executor)  # fmt: skip
    except ResumeError:
        raise  # nothing of this session was recorded: the stopped run stays as it was
    except BaseException:
        try:  # report what was recorded; the run's own error is the one to tell
            analyse(out)
            write_report(out)
        except TwinError:
            pass
        raise
    analyse(out)
    write_report(out)
    return meta


def bench(
    scenario: str | Path | BenchScenario = "paper",
    out: str | Path | None = None,
    *,
    trackers: Sequence[str] | None = None,
    seed: int | None = None,
    force: bool = False,
    workers: int | None = None,
    progress: Progress | None = None,
) -> Results:
    """Run the paper's protocol of ``scenario`` on the twin into ``out`` (default
    ``runs/<id>``; a non-empty folder only with ``force``) on ``workers`` processes
    (default every core; 1 runs in this process), and return its results."""
    from twin.bench.executors import LocalPool
    from twin.run_folder import make_out_dir

    plan = load(scenario, trackers, seed)
    workers = os.cpu_count() or 1 if workers is None else workers
    if workers < 1:
        raise UsageError(f"workers = {workers}: expected an integer >= 1")
    folder = make_out_dir(out if out is not None else f"runs/{plan.scenario.id}", force)
    executor = LocalPool(workers) if workers > 1 else None
    try:
        run(plan, folder, progress=progress, source=scenario_source(scenario), executor=executor)
    finally:
        if executor is not None:
            executor.close()
    return Results.load(folder)


def report(run_dir: str | Path) -> tuple[Path, Path]:
    """Recompute ``results.json`` and the report of a run folder; returns
    ``(report.md, report.html)``."""
    from twin.report.analysis import analyse
    from twin.report.document import write_report

    run_dir = Path(run_dir)
    analyse(run_dir)  # a damaged run folder is an error before results.json is touched
    return write_report(run_dir)


def results(run_dir: str | Path) -> Results:
    """The results of a run folder (``results.json``, read and checked)."""
    return Results.load(Path(run_dir))


def scenario_source(scenario: str | Path | BenchScenario) -> dict:
    """run.json's record of the file a run's scenario came from (nothing for an
    object built in Python: the run folder's ``scenario.toml`` is its record)."""
    import hashlib

    from twin.scenario import find_scenario

    if isinstance(scenario, BenchScenario):
        return {}
    path = find_scenario(scenario)
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    return {"scenario_file": str(path.resolve()), "scenario_sha256": digest}


__all__ = ["Progress", "bench", "load", "report", "results", "run", "scenario_source"]
