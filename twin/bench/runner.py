"""The benchmark runner: a run plan (``twin/bench/plan.py``) on a backend, into a
run folder.  Trackers that need the same tool and camera settings share one
capture (the twin renders each frame once for all of them); each capture group's
units run in this process, one after another (``twin/bench/capture.py``), or as
tasks of an executor (``twin/bench/dispatch.py``).  ``run.json`` records what ran
and how it went; ``frames.csv`` holds a row per tracker and frame.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path

from twin.backend import Backend
from twin.bench.capture import FrameObserver, GroupRun, Progress
from twin.bench.executors import Executor
from twin.bench.plan import RunPlan
from twin.config import plain_values
from twin.output import WriteFailed
from twin.provenance import git_revision, json_settings, machine, versions
from twin.reference import REFERENCE_FILE
from twin.run_writer import RunWriter
from twin.sim.backend import SimBackend

#: The run folder's copy of its scenario, fully resolved (its bases merged, its
#: trackers' tools and emitters filled in, --trackers and --seed applied).
RESOLVED_SCENARIO = "scenario.toml"


def render_info(backend: Backend, render) -> dict:
    """What drew a run's frames beside the backend's OpenGL (the path tracer's
    version, variant and LLVM), where the backend says."""
    describe = getattr(backend, "describe_render", None)
    return describe(render) if describe is not None else {}


def run_metadata(plan: RunPlan, backend: Backend) -> dict:
    """run.json of a new run (SI units; tracker settings as JSON values)."""
    scenario = plan.scenario
    return {
        "scenario": scenario.id,
        **plan.source.record(),
        "description": scenario.description,
        "seed": scenario.seed,
        "backend": backend.name,
        "backend_info": backend.describe(),
        "camera": plan.camera.name,
        "camera_device": plan.camera.device,
        "phases": list(scenario.phases),
        "reference": scenario.reference,
        "realism": scenario.realism.describe() if scenario.realism.enabled else None,
        "scene": None if scenario.scene.default else plain_values(scenario.scene),
        # MuJoCo's renderer alone (None), or the path tracer's settings and build
        "render": None
        if scenario.render.default
        else {**plain_values(scenario.render), **render_info(backend, scenario.render)},
        "gt": {
            "s": list(scenario.gt.s),
            "u_ref": scenario.gt.u_ref,
            "k": scenario.gt.k,
            "n": scenario.gt.n,
        },
        "trackers": {
            t.name: {
                "tool": t.tool.name,
                # what the analysis needs of the tool, so that the run folder is read
                # where the tool is not registered (a plugin's, on another node)
                "tool_model": {
                    "tip": t.tool.model.tip.tolist(),
                    "markers": t.tool.model.markers.tolist(),
                },
                "fps": t.run.fps,
                "emitter": t.run.emitter,
                "settings": json_settings(t.config),
                "filter": plain_values(t.run.filter) if t.run.filter else None,
            }
            for t in plan.trackers
        },
        "versions": versions(),
        "git": git_revision(),
        "machine": machine(),
        "groups": {t.name: g.group.label for g in plan.groups for t in g.trackers},
        # the protocol's units in order: frames.csv holds them so, however they ran
        "units": [u.key for g in plan.groups for u in g.units],
        "intrinsics": plan.reported_intrinsics(),
        "completed_units": [],
    }


def open_run(
    plan: RunPlan, out: Path, backend: Backend, resume: bool = False,
    executor: Executor | None = None, observers: Sequence[FrameObserver] = (),
) -> RunWriter:  # fmt: skip
    """The run folder ``out`` opened for ``plan``: a new run's run.json, frames.csv's
    header, its scenario and reference, or with ``resume`` the stopped run reopened
    (its completed units kept). When this fails (the folder taken by another writer,
    not writable, not a stopped run of ``plan``), nothing of this session is written.
    An ``executor`` runs the twin's units only, without ``observers``."""
    if executor is not None and (backend.name != "sim" or observers):
        raise ValueError("an executor runs the twin's units without observers")
    metadata = None if resume else run_metadata(plan, backend)
    if resume:
        writer = RunWriter.resume(out, plan.id)
    else:
        files = {RESOLVED_SCENARIO: plan.source.resolved}
        if plan.reference is not None:
            files[REFERENCE_FILE] = plan.reference.text
        writer = RunWriter(out, metadata, files=files)
    if executor is not None:
        writer.metadata["executor"] = {"name": executor.name, "workers": executor.workers}
    return writer


def run_units(
    plan: RunPlan,
    writer: RunWriter,
    backend: Backend,
    progress: Progress | None = None,
    observers: Sequence[FrameObserver] = (),
    executor: Executor | None = None,
) -> dict:
    """Every unit of ``plan`` that ``writer``'s folder has not completed, on ``backend``
    (in this process, or as ``executor``'s tasks); run.json ends ``complete``,
    ``interrupted`` (Ctrl-C) or ``failed`` with its error. Returns the metadata."""
    done = set(writer.metadata.get("completed_units", []))
    # A resumed run adds this session's wall and protocol time to the earlier ones.
    earlier_wall = writer.metadata.get("wall_s", 0.0)
    protocol_s = writer.metadata.get("protocol_s", 0.0)
    wall_start, status, error = time.perf_counter(), "complete", None
    try:
        if executor is None:
            protocol_s += _run_here(plan, backend, writer, done, progress, observers)
        else:
            from twin.bench.dispatch import run_on_executor

            protocol_s += run_on_executor(executor, plan, writer, done, progress)
    except KeyboardInterrupt as e:
        status, error = "interrupted", e
        raise
    except Exception as e:  # the rig failed mid-run, or the disk: what was recorded is kept
        status, error = "failed", e
        writer.metadata["error"] = f"{type(e).__name__}: {e}"
        raise
    finally:
        wall = earlier_wall + time.perf_counter() - wall_start
        try:
            writer.close(
                status,
                wall_s=wall,
                protocol_s=protocol_s,
                real_time_factor=protocol_s / wall if wall else None,
                backend_info=backend.describe(),
            )
        except WriteFailed:
            if error is None:
                raise  # the run's own error, if it had one, is the one to tell
    return writer.metadata


def run_bench(
    plan: RunPlan,
    out: Path,
    progress: Progress | None = None,
    resume: bool = False,
    backend: Backend | None = None,
    observers: Sequence[FrameObserver] = (),
    executor: Executor | None = None,
) -> dict:
    """Run ``plan`` on ``backend`` (default the twin) into ``out``; returns the run metadata.

    ``resume``: continue the stopped run in ``out``, keeping its completed units;
    ``observers`` see every recorded frame.  ``executor`` (the twin only): run the
    units as its tasks, each in a worker process, the same frames as in this
    process; without one they run here, one after another.
    """
    backend = backend or SimBackend()
    writer = open_run(plan, out, backend, resume, executor, observers)
    return run_units(plan, writer, backend, progress, observers, executor)


def _run_here(
    plan: RunPlan, backend: Backend, writer: RunWriter, done: set[str],
    progress: Progress | None, observers: Sequence[FrameObserver],
) -> float:  # fmt: skip
    """Every unit not in ``done``, in this process, in protocol order; protocol seconds."""
    protocol_s = 0.0
    live = list(observers)  # shared by the groups: one that fails is dropped for the run
    for group in plan.groups:
        units = [u for u in group.units if u.key not in done]
        if not units:
            continue
        session = backend.session(group.group, group.intrinsics, plan.settings)
        try:
            run = GroupRun(group, plan.seed, session, writer, progress, live)
            for unit in units:
                protocol_s += run.run_unit(unit)
                writer.unit_done(unit.key)
        finally:
            session.close()
    return protocol_s
