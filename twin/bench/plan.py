"""A bench scenario made runnable: its trackers resolved against the tracker
registry, grouped into captures, and checked against the backend's arm and
the D435i before anything is written.

A tracker's streams come from the tracker built with its settings (``ir-pnp``
with ``stream = "ir2"`` reads ir2), never from its registration alone.
"""

from __future__ import annotations

from dataclasses import replace

from trackers.base import REGISTRY, Tracker, create
from trackers.plugins import plugin_problems
from twin.backend import CaptureGroup
from twin.bench_scenario import MAX_DURATION_S, BenchScenario, TrackerRun, read_bench
from twin.camera_spec import CameraSpec, load_camera_spec
from twin.config import ConfigError, check_distinct, from_table
from twin.interfaces import JointLimits
from twin.tools import get_tool, tool_names


def tracker_config(run: TrackerRun) -> object:
    """The tracker's config dataclass with the run's ``settings`` applied (validated)."""
    return from_table(REGISTRY[run.name].config, run.settings, f"trackers.{run.name}.settings")


def build_tracker(run: TrackerRun) -> Tracker:
    """The tracker of ``run``, configured by its settings, on its tool's model."""
    return create(run.name, tracker_config(run), get_tool(run.tool).model if run.tool else None)


def resolve(run: TrackerRun) -> TrackerRun:
    """``run`` with its tool and emitter filled in from the registries; ConfigError on
    an unknown tracker, a tool it does not track, or a bad setting."""
    if run.name not in REGISTRY:
        known = ", ".join(sorted(n for n, e in REGISTRY.items() if e.streams))
        raise ConfigError(
            f"trackers.name = {run.name!r}: expected one of {known}" + plugin_problems()
        )
    entry = REGISTRY[run.name]
    if not entry.streams:
        raise ConfigError(
            f"trackers.name = {run.name!r}: a pose log is not run on the rig; score an "
            "external tracker's log against a run's GT with `twin score LOG --run RUN_DIR`"
        )
    if run.tool is not None and run.tool != entry.tool:
        # another layout of the same markers (models/tools: active-compact, ...)
        kind = get_tool(entry.tool).marker_kind
        alike = [t for t in tool_names() if get_tool(t).marker_kind == kind]
        if run.tool not in alike:
            raise ConfigError(
                f"trackers.tool = {run.tool!r} for {run.name}: it tracks a tool with "
                f"{kind} markers ({', '.join(alike)})"
            )
    # the tool decides the projector unless the scenario does (tool.toml: emitter)
    emitter = get_tool(run.tool or entry.tool).emitter if run.emitter is None else run.emitter
    resolved = replace(run, tool=run.tool or entry.tool, emitter=emitter)
    tracker_config(resolved)  # settings are checked now, not mid-run
    return resolved


def resolve_all(scenario: BenchScenario) -> BenchScenario:
    return replace(scenario, trackers=tuple(resolve(r) for r in scenario.trackers))


def select_trackers(scenario: BenchScenario, names: list[str] | None) -> BenchScenario:
    """The trackers ``names`` (``--trackers``): the scenario's own with its settings,
    any other registered tracker with its defaults (a plugin's too), in the order
    given; ConfigError names one that is neither."""
    if not names:
        return scenario
    own = {r.name: r for r in scenario.trackers}
    for n in names:
        if n not in own and n not in REGISTRY:
            rig = ", ".join(sorted(x for x, e in REGISTRY.items() if e.streams))
            raise ConfigError(
                f"--trackers {n!r}: not a tracker of {scenario.id} ({', '.join(own)}) "
                f"nor a registered one ({rig}; `twin trackers`)" + plugin_problems()
            )
    check_distinct(list(names), "--trackers")
    runs = tuple(own.get(n) or resolve(TrackerRun(name=n)) for n in names)
    return replace(scenario, trackers=runs)


def load_bench(name_or_path: str) -> BenchScenario:
    """Read a bench scenario and resolve its trackers; ConfigError names the file and key."""
    scenario = read_bench(name_or_path)
    try:
        return resolve_all(scenario)
    except ConfigError as e:
        raise ConfigError(f"{name_or_path}: {e}") from None


def group_trackers(scenario: BenchScenario) -> list[CaptureGroup]:
    """Capture groups: the trackers of one tool, frame rate, emitter and stream modes."""
    groups: dict[tuple, list[TrackerRun]] = {}
    for r in scenario.trackers:
        sizes = {"color": r.color, "ir1": r.ir, "ir2": r.ir, "depth": r.depth}
        groups.setdefault((r.tool, r.fps, r.emitter, tuple(sizes.items())), []).append(r)
    out = []
    for (tool, fps, emitter, sizes), runs in groups.items():
        streams: list[str] = []
        for r in runs:
            streams += [s for s in build_tracker(r).streams if s not in streams]
        out.append(
            CaptureGroup(
                tool, fps, emitter, dict(sizes), tuple(streams), tuple(r.name for r in runs)
            )
        )
    return out


def runs_of(group: CaptureGroup, scenario: BenchScenario) -> list[TrackerRun]:
    """The scenario's tracker runs of ``group``, in its order."""
    by_name = {r.name: r for r in scenario.trackers}
    return [by_name[n] for n in group.trackers]


def validate(scenario: BenchScenario, limits: JointLimits, spec: CameraSpec | None = None) -> None:
    """Check everything a run will ask of the rig before anything is written.

    ConfigError names the configuration or trajectory sample outside the
    arm's ``limits``, or a camera mode the D435i does not offer.
    """
    spec = spec or load_camera_spec()
    for group in group_trackers(scenario):
        for s in group.streams:
            try:
                spec.mode(s, group.sizes[s])
            except ValueError as e:
                raise ConfigError(f"trackers ({group.label}): {e}") from None
        first = group.streams[0]
        if group.fps not in spec.mode(first, group.sizes[first]).fps:
            raise ConfigError(f"trackers ({group.label}).fps = {group.fps}: not offered by {first}")
        realism = scenario.realism
        if realism.motion.enabled:
            delay = realism.camera.color_delay_s if realism.camera.enabled else 0.0
            try:
                realism.motion.check_period(delay, group.fps, group.streams)
            except ValueError as e:
                raise ConfigError(f"trackers ({group.label}): {e}") from None
    try:
        if scenario.static and "static" in scenario.phases:
            for i, c in enumerate(scenario.static.configurations):
                limits.check(c.q, what=f"static.configurations[{i}] ({c.name})")
        dyn = scenario.dynamic
        if dyn and "dynamic" in scenario.phases and dyn.motion == "loop":
            for i, w in enumerate(dyn.waypoints):
                limits.check((w.slide, w.yaw, w.pitch), what=f"dynamic.waypoints[{i}]")
            for i, q in enumerate(dyn.joint_path()):
                limits.check(q, what=f"dynamic path sample {i} (from dynamic.waypoints)")
        elif dyn and "dynamic" in scenario.phases:
            from twin.bench.motion import dynamic_trajectory

            # freehand and imported motion are built within the limits; building them
            # here checks the box against the limits and the file, line by line
            tool = group_trackers(scenario)[0].tool
            trajectory, _ = dynamic_trajectory(dyn, tool, limits, scenario.scene)
            if trajectory.duration > MAX_DURATION_S:
                raise ConfigError(
                    f"dynamic ({dyn.motion}) lasts {trajectory.duration:.0f} s: expected at "
                    f"most {MAX_DURATION_S:g} s"
                )
    except ValueError as e:
        raise ConfigError(str(e)) from None
