"""A run's units as tasks of an executor (``twin/bench/executors.py``: a process
pool or Ray): each unit runs in a worker process on the twin, into its own part of
the run folder, and joins ``frames.csv`` as it finishes (the run's writer puts the
units in the protocol's order at the end).  A unit starts from its
canonical state (``twin/bench/plan.py``), so a worker gives the frames a run in
one process gives."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from twin.bench.capture import GroupRun, Progress
from twin.bench.executors import Executor, Task
from twin.bench.plan import RunPlan
from twin.run_writer import PartWriter, RunWriter
from twin.sim.backend import SimBackend


def run_on_executor(
    executor: Executor, plan: RunPlan, writer: RunWriter, done: set[str],
    progress: Progress | None,
) -> float:  # fmt: skip
    """Every unit not in ``done`` as a task of ``executor``; each finished unit's rows
    join frames.csv as it finishes (in any order: ``RunWriter.order`` sorts them);
    the protocol seconds they covered."""
    frames: dict[str, int] = {}
    moving: set[str] = set()
    tasks: list[Task] = []
    for group in plan.groups:
        for unit in group.units:
            if unit.key in done:
                continue
            frames[unit.key] = unit.frames
            if unit.phase == "dynamic":
                moving.add(unit.key)
            tasks.append(Task(unit.key, run_unit_task, (plan, group.index, unit.key,
                                                        str(writer.out))))  # fmt: skip
    # the longest first, so the workers end together: a moving frame renders every
    # stream anew (and its sub-frames), a still one mostly reuses its picture
    tasks.sort(key=lambda t: (t.key not in moving, -frames[t.key]))
    total, finished, start = sum(frames.values()), 0, time.perf_counter()
    protocol_s = 0.0
    label = f"{plan.id} on {executor.workers} {executor.name} workers"

    def unit_finished(key: str) -> None:
        nonlocal finished, protocol_s
        part = writer.take_part(key)
        for text in part["warnings"]:  # a worker's stderr may be another machine's
            print(text, file=sys.stderr)
        protocol_s += part["protocol_s"]
        finished += frames[key]
        if progress:
            progress(label, finished, total, finished / max(time.perf_counter() - start, 1e-9))

    if progress and total:
        progress(label, 0, total, 0.0)
    try:
        executor.run(tasks, unit_finished)
    finally:
        writer.take_partial_parts()  # the frames of units cut short are kept too
    return protocol_s


#: The capture group a worker process ran last, kept for its next unit of the same
#: group: its rig is compiled and its trackers built once per worker, not per unit.
_WORKER_GROUP: tuple[tuple[str, int], GroupRun] | None = None


def run_unit_task(plan: RunPlan, group_index: int, key: str, out: str) -> None:
    """One unit of ``plan`` in a worker process, on the twin: its rows into
    ``out/parts`` (started anew, so a unit run again after its worker died leaves
    one copy), its protocol seconds beside them."""
    global _WORKER_GROUP
    ident = (plan.source.digest, group_index)
    if _WORKER_GROUP is None or _WORKER_GROUP[0] != ident:
        if _WORKER_GROUP is not None:
            _WORKER_GROUP[1].session.close()
            _WORKER_GROUP = None
        group = plan.groups[group_index]
        session = SimBackend().session(group.group, group.intrinsics, plan.settings)
        _WORKER_GROUP = (ident, GroupRun(group, plan.seed, session, writer=None))
    run = _WORKER_GROUP[1]
    with PartWriter(Path(out), key) as part:
        run.writer = part
        part.protocol_s = run.run_unit(run.plan.unit(key))
