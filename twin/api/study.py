"""A study of influence factors swept from Python (``twin sweep``): its units planned
and checked before anything is written, run on a process pool or Ray, one tidy
table and a report."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

from twin.api.benchmark import run
from twin.errors import UsageError

if TYPE_CHECKING:
    from twin.bench.plan import RunPlan


class StudyOutputs(NamedTuple):
    """What a study wrote: its id, its units' count and its table and report."""

    study: str
    units: int
    table: Path
    parquet: Path
    report: Path


def _workers(workers: int | None) -> int:
    """The units' worker count: every core by default; UsageError below one."""
    workers = os.cpu_count() or 1 if workers is None else workers
    if workers < 1:
        raise UsageError(f"--workers {workers}: expected an integer >= 1")
    return workers


def _unit_executor(workers: int, ray: str | None):
    """The executor of a study's or a selection's units: a process pool of ``workers``,
    or Ray (``ray``: "" for a local cluster, else its address)."""
    from twin.bench.executors import LocalPool, RayExecutor, UnitFailed

    try:
        return LocalPool(workers) if ray is None else RayExecutor(ray or None, workers)
    except UnitFailed as e:  # Ray not installed
        raise UsageError(str(e)) from None


def _open_study(folder: Path, spec, resume: bool, force: bool) -> Path:
    """The study's folder, new (``force``: over a non-empty one) or, with ``resume``,
    the stopped study's own, locked and with the study's record written."""
    from twin.config import plain_values
    from twin.output import lock_folder
    from twin.run_writer import make_out_dir
    from twin.study import StudyRecordError, read_record, write_record

    if resume:
        try:
            held = read_record(folder)
        except StudyRecordError as e:
            raise UsageError(f"--resume: {e}") from None
        if held.study != plain_values(spec):
            raise UsageError(f"--resume: {folder} ran another study (or this one changed)")
        lock_folder(folder)
    else:
        folder = make_out_dir(folder, force)
    write_record(folder, spec)
    return folder


def sweep(
    study: str | Path,
    out: str | Path,
    *,
    workers: int | None = None,
    ray: str | None = None,
    resume: bool = False,
    force: bool = False,
    progress: Callable[[int, int], None] | None = None,
    checked: Callable[[int, int], None] | None = None,
) -> StudyOutputs:
    """Run a study's units into ``out`` and write its tidy table and report; every unit
    is checked before anything is written.

    Parameters
    ----------
    study : str or Path
        A study file or a shipped study id (`twin scenarios`).
    out : str or Path
        The study's folder.
    workers : int, optional
        Worker processes of the pool (default every core), or a local Ray's CPUs.
    ray : str, optional
        Run on Ray: ``""`` for a local cluster, else the cluster's address.
    resume : bool
        Run what a stopped study in ``out`` left.
    force : bool
        Write into a non-empty ``out``.
    progress : callable, optional
        ``progress(units done, units in all)``.
    checked : callable, optional
        ``checked(units checked, units in all)`` while the plan is checked.

    Returns
    -------
    StudyOutputs
        The study's id, its units' count, its table and its report.
    """
    from twin.bench.executors import UnitFailed, refuse_unguarded
    from twin.bench.study import prepare, run_study, write_table
    from twin.output import WriteFailed, release_lock
    from twin.report.study import write_study_report
    from twin.study import read_study

    workers = _workers(workers)
    spec, base = read_study(str(study))
    units, plans = prepare(spec, base, checked)  # every unit planned before --out is made
    if ray is None:
        refuse_unguarded()  # before --out is made
    executor = _unit_executor(workers, ray)  # a cluster refused before --out is made
    try:
        folder = _open_study(Path(out), spec, resume, force)
    except BaseException:
        executor.close()
        raise
    try:
        rows = run_study(units, plans, folder, study_unit, executor, progress)
        csv_path, parquet = write_table(rows, folder)
        _, page = write_study_report(folder, spec, rows, [folder / "units" / u.name for u in units])
    except (UnitFailed, WriteFailed) as e:  # a unit that kept failing, or the disk
        raise UsageError(f"{e}; the units done so far are in {folder / 'units'} (--resume "
                         "runs the rest)") from None  # fmt: skip
    finally:
        executor.close()
        release_lock(folder)
    return StudyOutputs(spec.id, len(units), csv_path, parquet, page)


def study_unit(unit: RunPlan, folder: str) -> str:
    """One unit of a study (its plan) in a worker process: its run and results.json
    (no report: the study has its table). The folder is cleared first: a unit whose
    worker died, or that a stopped study left half-way, runs again from its start."""
    import shutil

    shutil.rmtree(folder, ignore_errors=True)
    run(unit, Path(folder), report=False)
    return folder
