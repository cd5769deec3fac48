"""The paper's protocol from Python: a scenario planned once (`plan`), run into a run
folder and analysed (`run`, `bench`), a run's report and results read back
(`report`, `results`, `rigs`)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from twin.bench_scenario import BenchScenario
from twin.errors import TwinError, UsageError
from twin.results import Results

if TYPE_CHECKING:  # the plan and the runner bring the trackers and the twin: not at import
    from twin.bench.capture import Progress
    from twin.bench.plan import RunPlan
    from twin.interfaces import JointLimits
    from twin.report.rigs import RigsSummary


def plan(
    scenario: str | Path | BenchScenario = "paper",
    *,
    trackers: Sequence[str] | None = None,
    seed: int | None = None,
    limits: JointLimits | None = None,
) -> RunPlan:
    """The run plan of ``scenario`` (a shipped id, a family's name, a file, or a
    scenario built in Python) on an arm with ``limits`` (default the twin's).

    Its lineage is merged, its camera and tools bound, ``trackers`` picked (the
    scenario's own with their settings, any other registered one with its defaults),
    ``seed`` applied, every tracker built, each capture group's dynamic phase derived
    and everything checked against the arm and the camera's modes; a
    `twin.errors.TwinError` names what is wrong before anything is written.

    Parameters
    ----------
    scenario : str, Path or BenchScenario
        What to run.
    trackers : sequence of str, optional
        The trackers to run, in this order (default: the scenario's).
    seed : int, optional
        The run's seed in place of the scenario's.
    limits : JointLimits, optional
        The arm's joint limits (the real arm's for a hardware run).

    Returns
    -------
    RunPlan
        Everything a run needs, frozen; ``plan.id`` is the scenario's id.
    """
    from twin.bench.plan import resolve

    return resolve(scenario, trackers=list(trackers) if trackers else None, seed=seed,
                   limits=limits)  # fmt: skip


def run(
    plan: RunPlan,
    out: str | Path,
    *,
    progress: Progress | None = None,
    resume: bool = False,
    backend=None,
    observers: Sequence = (),
    executor=None,
    report: bool = True,
) -> dict:
    """Run ``plan`` into the run folder ``out`` (made by the caller), then write its
    ``results.json`` and report.

    If the run stops (Ctrl-C, or the real rig fails mid-run) what was recorded is
    analysed and reported before the exception goes on.

    Parameters
    ----------
    plan : RunPlan
        What to run (`plan`).
    out : str or Path
        The run folder, made (and locked) by the caller.
    progress : callable, optional
        ``progress(label, done, total, frames_per_s)``.
    resume : bool
        Continue the stopped run in ``out``, keeping its completed units.
    backend : Backend, optional
        The rig (default the twin, `twin.sim.backend.SimBackend`).
    observers : sequence of FrameObserver
        Each sees every recorded frame (a live viewer, OpenIGTLink).
    executor : Executor, optional
        Runs the twin's units on a process pool or Ray (default: in this process).
    report : bool
        Also write the report (False: ``results.json`` alone).

    Returns
    -------
    dict
        run.json's metadata as the run ended.
    """
    from twin.bench.runner import open_run, run_units
    from twin.output import WriteFailed, release_lock
    from twin.report.analysis import analyse
    from twin.report.document import write_report
    from twin.sim.backend import SimBackend

    out = Path(out)
    backend = backend or SimBackend()
    if isinstance(backend, SimBackend):  # the hardware's is checked as it connects
        backend.check(plan.id, plan.settings, plan.capture_groups, plan.static_configurations)
    try:
        # refused (the folder another writer's, not writable, not this plan's stopped
        # run): nothing of this session is written, and nothing is analysed
        writer = open_run(plan, out, backend, resume, executor, observers)
        try:
            meta = run_units(plan, writer, backend, progress, observers, executor)
        except WriteFailed:
            raise  # the disk refused: run.json says so, nothing more is written
        except BaseException:
            try:  # report what was recorded; the run's own error is the one to tell
                analyse(out)
                if report:
                    write_report(out)
            except (TwinError, OSError):
                pass
            raise
        analyse(out)
        if report:
            write_report(out)
    finally:
        release_lock(out)  # the run folder, locked by its writer, is free again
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
    (default every core; 1 runs in this process), and return its results.

    Parameters
    ----------
    scenario : str, Path or BenchScenario
        A shipped id, a family's name, a file, or a scenario built in Python.
    out : str or Path, optional
        The run folder.
    trackers : sequence of str, optional
        The trackers to run (default: the scenario's).
    seed : int, optional
        The run's seed in place of the scenario's.
    force : bool
        Write into a non-empty ``out``.
    workers : int, optional
        Worker processes (default every core).
    progress : callable, optional
        ``progress(label, done, total, frames_per_s)``.

    Returns
    -------
    Results
        The run's results (SI units: m, rad, s).
    """
    from twin.bench.executors import LocalPool, refuse_unguarded
    from twin.run_writer import make_out_dir

    planned = plan(scenario, trackers=trackers, seed=seed)
    workers = os.cpu_count() or 1 if workers is None else workers
    if workers < 1:
        raise UsageError(f"workers = {workers}: expected an integer >= 1")
    if workers > 1:
        refuse_unguarded()  # before --out is made
    folder = make_out_dir(out if out is not None else f"runs/{planned.id}", force)
    executor = LocalPool(workers) if workers > 1 else None
    try:
        run(planned, folder, progress=progress, executor=executor)
    finally:
        if executor is not None:
            executor.close()
    return Results.load(folder)


def report(run_dir: str | Path) -> tuple[Path, Path]:
    """Recompute ``results.json`` and the report of a run folder.

    Parameters
    ----------
    run_dir : str or Path
        A run folder of `twin bench` (or of `twin score`).

    Returns
    -------
    tuple of Path
        ``(report.md, report.html)``.
    """
    from twin.output import lock_folder, release_lock
    from twin.report.analysis import analyse
    from twin.report.document import write_report

    run_dir = Path(run_dir)
    taken = run_dir.is_dir() and lock_folder(run_dir)  # not while a run writes it
    try:
        analyse(run_dir)  # a damaged run folder is an error before results.json is touched
        return write_report(run_dir)
    finally:
        if taken:
            release_lock(run_dir)


def results(run_dir: str | Path) -> Results:
    """The results of a run folder.

    Parameters
    ----------
    run_dir : str or Path
        A run folder with its ``results.json``.

    Returns
    -------
    Results
        ``results.json``, read and checked (SI units: m, rad, s).
    """
    return Results.load(Path(run_dir))


def rigs(run_dir: str | Path) -> RigsSummary:
    """What ``twin bench --rigs N`` found.

    Parameters
    ----------
    run_dir : str or Path
        The folder of ``twin bench --rigs N`` (its ``rigs.json``).

    Returns
    -------
    RigsSummary
        Every results.json cell across the rigs: median, 5-95 % band, each rig's value.
    """
    from twin.report.rigs import read_rigs

    return read_rigs(run_dir)
