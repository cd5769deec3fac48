"""A selection task run from Python (``twin select``, the pre-selection tool): every
compatible candidate planned on every rig instance, run as a study's units, and
ranked against the task's requirements."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

from twin.api.study import _unit_executor, _workers, study_unit
from twin.errors import UsageError


class SelectionOutputs(NamedTuple):
    """What a selection wrote: its id, candidates, units, tables and report, and the
    selected candidates (best first)."""

    task: str
    candidates: int
    units: int
    table: Path
    report: Path
    selected: tuple[str, ...]


#: A selection folder's record of its task (``--resume`` checks it is the same).
TASK_RECORD = "task.json"


def select(
    task: str | Path,
    out: str | Path,
    *,
    workers: int | None = None,
    ray: str | None = None,
    resume: bool = False,
    force: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> SelectionOutputs:
    """Run a selection task (``twin select``): every compatible candidate on every rig
    instance as a unit of a study (each checked before anything is written), then its
    tables and its ranked report.

    Parameters
    ----------
    task : str or Path
        A task file or a shipped task id (`twin scenarios`).
    out : str or Path
        The selection's folder.
    workers : int, optional
        Worker processes of the pool (default every core), or a local Ray's CPUs.
    ray : str, optional
        Run on Ray: ``""`` for a local cluster, else the cluster's address.
    resume : bool
        Run what a stopped selection in ``out`` left.
    force : bool
        Write into a non-empty ``out``.
    progress : callable, optional
        ``progress(units done, units in all)``.

    Returns
    -------
    SelectionOutputs
        Its id, candidates, units, tables and report.
    """
    import json
    import time

    from twin.bench.executors import UnitFailed, refuse_unguarded
    from twin.bench.select import plan_task, unit_measures
    from twin.bench.study import run_study, write_table
    from twin.config import plain_values, read_json_table
    from twin.output import WriteFailed, lock_folder, release_lock, write_json
    from twin.report.select import summarise, write_select_report
    from twin.run_writer import make_out_dir
    from twin.task import read_task

    start = time.perf_counter()
    workers = _workers(workers)
    spec = read_task(str(task))
    units, plans, rejected = plan_task(spec)
    if ray is None:
        refuse_unguarded()  # before --out is made
    executor = _unit_executor(workers, ray)  # a cluster refused before --out is made
    try:
        folder = Path(out)
        record = {"schema": "tracking-twin/task/1", "task": plain_values(spec)}
        if resume:
            held = read_json_table(
                folder / TASK_RECORD,
                UsageError,
                f"--resume: {folder} has no {TASK_RECORD}: not a selection",
            )
            if held.get("task") != json.loads(json.dumps(record["task"])):
                raise UsageError(f"--resume: {folder} ran another task (or this one changed)")
            lock_folder(folder)
        else:
            folder = make_out_dir(folder, force)
        write_json(folder / TASK_RECORD, record, folder)
    except BaseException:
        executor.close()
        raise
    where = f"Ray ({ray or 'local'})" if ray is not None else f"{workers} pool workers"
    already: list[int] = []

    def counted(done: int, total: int) -> None:
        if not already:
            already.append(done)  # the units a resume found complete
        if progress:
            progress(done, total)

    try:
        run_study(units, plans, folder, study_unit, executor, counted)
        measures = [{**u.values, **unit_measures(folder / "units" / u.name,
                                                 spec.requirements.percentile)}
                    for u in units]  # fmt: skip
        rows = summarise(spec, measures)
        table, _ = write_table([{k: v for k, v in m.items() if k != "poses"} for m in measures],
                               folder, "select")  # fmt: skip
        write_table(
            [
                {
                    **{k: v for k, v in r.items() if k != "reasons"},
                    "reasons": "; ".join(r["reasons"]),
                }
                for r in rows
            ],
            folder,
            "candidates",
        )
        ran = f"{len(units) - already[0]} units ran on {where}"
        if already[0]:
            ran += f" ({already[0]} were complete already)"
        _, page = write_select_report(folder, spec, rows, measures, rejected,
                                      time.perf_counter() - start, ran)  # fmt: skip
    except (UnitFailed, WriteFailed) as e:  # a unit that kept failing, or the disk
        raise UsageError(f"{e}; the units done so far are in {folder / 'units'} (--resume "
                         "runs the rest)") from None  # fmt: skip
    finally:
        executor.close()
        release_lock(folder)
    chosen = tuple(r["candidate"] for r in rows if r["selected"])
    return SelectionOutputs(spec.id, len(rows), len(units), table, page, chosen)
