"""The benchmark runner: the paper's protocol on an Arm, a Camera and a GT
source, for every tracker of a scenario.

Trackers that need the same tool and camera settings share one capture (the
twin renders each frame once for all of them).  For each group: the static
phase moves the arm to each configuration, lets it settle, captures the
frames and tracks them; the dynamic phase follows the programmed trajectory
while capturing.  Every frame of every tracker becomes a row of
``frames.csv``; a tracker that raises has that frame recorded as failed
with the message, and the run goes on.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from trackers.base import REGISTRY, ToolEstimate, create
from twin.camera_spec import load_camera_spec
from twin.interfaces import Arm, Camera, GroundTruth, Intrinsics, StreamEnded
from twin.protocol import BenchScenario, TrackerRun
from twin.recording import RunWriter, git_revision, machine, pose_values, versions
from twin.rig import SimRig
from twin.sim_arm import HOME, SimArm
from twin.sim_camera import SimCamera

Progress = Callable[[str, int, int, float], None]


@dataclass
class Group:
    """Trackers that share one tool and one camera setting."""

    tool: str
    fps: int
    emitter: bool
    sizes: dict[str, tuple[int, int] | None]
    runs: list[TrackerRun] = field(default_factory=list)

    @property
    def streams(self) -> tuple[str, ...]:
        out: list[str] = []
        for r in self.runs:
            out += [s for s in REGISTRY[r.name].streams if s not in out]
        return tuple(out)

    @property
    def label(self) -> str:
        return "+".join(r.name for r in self.runs)


def group_trackers(scenario: BenchScenario) -> list[Group]:
    groups: dict[tuple, Group] = {}
    for r in scenario.trackers:
        sizes = {"color": r.color, "ir1": r.ir, "ir2": r.ir, "depth": r.depth}
        key = (r.tool, r.fps, r.emitter, tuple(sizes.items()))
        groups.setdefault(key, Group(r.tool, r.fps, r.emitter, sizes)).runs.append(r)
    return list(groups.values())


def validate(scenario: BenchScenario) -> None:
    """Check everything a run will ask of the rig before anything is written.

    ConfigError names the configuration or trajectory sample outside the
    joint limits, or a camera mode the D435i does not offer.
    """
    from twin.config import ConfigError

    spec = load_camera_spec()
    limits = SimRig("active").limits
    for group in group_trackers(scenario):
        for s in group.streams:
            try:
                spec.mode(s, group.sizes[s])
            except ValueError as e:
                raise ConfigError(f"trackers ({group.label}): {e}") from None
        if group.fps not in spec.mode(group.streams[0], group.sizes[group.streams[0]]).fps:
            raise ConfigError(
                f"trackers ({group.label}).fps = {group.fps}: not offered by {group.streams[0]}"
            )
    try:
        if scenario.static and "static" in scenario.phases:
            for i, c in enumerate(scenario.static.configurations):
                limits.check(c.q, what=f"static.configurations[{i}] ({c.name})")
        if scenario.dynamic and "dynamic" in scenario.phases:
            for i, q in enumerate(scenario.dynamic.joint_path()):
                limits.check(q, what=f"dynamic path sample {i} (from dynamic.waypoints)")
    except ValueError as e:
        raise ConfigError(str(e)) from None


def safe_track(tracker, frames, stream: str) -> ToolEstimate:
    """``track``, with an exception turned into a failed frame that names it."""
    try:
        return tracker.track(frames)
    except Exception as e:  # noqa: BLE001  (a tracker bug must not end the run)
        return ToolEstimate(stream, reason=f"tracker raised {type(e).__name__}: {e}")


def _row(
    run: str, phase: str, config: str, k: int, t: float, e: ToolEstimate, gt, model, intr
) -> dict:
    """One frames.csv row; marker image points (detected and true) where the tool has markers."""
    tip_T = model.tip
    row = {
        "tracker": run,
        "phase": phase,
        "config": config,
        "frame": k,
        "t": t,
        "stream": e.stream,
        "detected": e.detected,
        "reason": e.reason,
        "fre": e.fre,
        "reproj_px": e.reprojection_px,
        "n_markers": e.n_markers,
        "track_ms": e.track_ms,
    }
    row.update(zip(("qw", "qx", "qy", "qz", "x", "y", "z"), pose_values(e.T_L_T), strict=True))
    row.update(
        zip(
            ("gt_qw", "gt_qx", "gt_qy", "gt_qz", "gt_x", "gt_y", "gt_z"),
            pose_values(gt.T_L_T),
            strict=True,
        )
    )
    tip = e.T_L_T[:3, :3] @ tip_T + e.T_L_T[:3, 3] if e.detected else np.full(3, np.nan)
    row.update(zip(("tip_x", "tip_y", "tip_z"), tip, strict=True))
    row.update(zip(("gt_tip_x", "gt_tip_y", "gt_tip_z"), gt.tip_L, strict=True))
    if e.points_L is not None:
        for i, p in enumerate(np.asarray(e.points_L)[:4]):
            row.update({f"p{i}_x": p[0], f"p{i}_y": p[1], f"p{i}_z": p[2]})
    if len(model.markers):
        for i, (u, v) in enumerate(intr.project(gt.markers_L)[:4]):
            row.update({f"gt_uv{i}_u": u, f"gt_uv{i}_v": v})
        if e.image_points is not None:
            for i, (u, v) in enumerate(np.asarray(e.image_points)[:4]):
                row.update({f"uv{i}_u": u, f"uv{i}_v": v})
    return row


def programmed_path(tool: str, stream: str, trajectory, intrinsics) -> np.ndarray:
    """Tooltip of the programmed trajectory in ``stream``'s lens frame, by forward kinematics."""
    rig = SimRig(tool, intrinsics)
    tips = []
    for q in trajectory.q:
        rig.set_configuration(q)
        tips.append(rig.ground_truth(stream).tip_L)
    return np.array(tips)


def tooltip_arc(tool: str, path_q: np.ndarray) -> np.ndarray:
    """Cumulative tooltip arc length (m) along a joint path."""
    rig = SimRig(tool)
    tips = []
    for q in path_q:
        rig.set_configuration(q)
        tips.append(rig.tip_M())
    return np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(tips, axis=0), axis=1))]


#: Each unit of a run (one configuration, or the dynamic loop) starts from a
#: canonical state: the arm at rest at the previous unit's target and the
#: clock at a fixed time, this much past the previous unit's frames (s), and
#: draws from its own generator spawned from the run's seed.  A resumed run
#: therefore repeats an uninterrupted one frame for frame.
UNIT_ALLOWANCE_S = 6.0


def unit_keys(group: Group, scenario: BenchScenario) -> list[str]:
    keys = []
    if "static" in scenario.phases:
        keys += [f"{group.label}/static/{c.name}" for c in scenario.static.configurations]
    if "dynamic" in scenario.phases:
        keys.append(f"{group.label}/dynamic")
    return keys


class Session(Protocol):
    """What the runner needs of a backend for one tracker group: an Arm, a
    Camera per unit, and a ground-truth source for the current state."""

    arm: Arm

    def begin_unit(
        self, previous_q: tuple[float, ...], clock: float, phase: str, config: str
    ) -> None:
        """Prepare a unit (the twin: a canonical state; hardware: the GT of ``config``)."""
        ...

    def camera(self, rng: np.random.Generator) -> Camera: ...

    def ground_truth(self, stream: str) -> GroundTruth: ...

    def close(self) -> None: ...


class Backend(Protocol):
    """Makes the Session of each tracker group; ``describe`` goes into run.json."""

    name: str

    def session(
        self, group: Group, intrinsics: dict[str, Intrinsics], scenario: BenchScenario
    ) -> Session: ...

    def describe(self) -> dict: ...


class SimSession:
    """The simulated backend of one tracker group: the rig with its arm and camera."""

    def __init__(self, group: Group, intrinsics: dict, spec, sensor) -> None:
        self.group, self.sensor = group, sensor
        self.rig = SimRig(group.tool, intrinsics, spec)
        self.arm = SimArm(self.rig)

    def begin_unit(
        self, previous_q: tuple[float, ...], clock: float, phase: str, config: str
    ) -> None:
        self.rig.set_configuration(previous_q)
        self.rig.data.time = clock

    def camera(self, rng: np.random.Generator) -> SimCamera:
        g = self.group
        return SimCamera(self.rig, g.streams, g.fps, g.emitter, self.sensor, rng)

    def ground_truth(self, stream: str) -> GroundTruth:
        return self.rig.ground_truth(stream)

    def close(self) -> None:
        pass


class SimBackend:
    """The digital twin: a simulated rig per tracker group."""

    name = "sim"

    def __init__(self) -> None:
        self.spec = load_camera_spec()

    def session(self, group: Group, intrinsics: dict, scenario: BenchScenario) -> SimSession:
        return SimSession(group, intrinsics, self.spec, scenario.sensor)

    def describe(self) -> dict:
        return {}


def _run_group(group, index, scenario, writer, spec, progress, done, backend) -> float:
    """Both phases for one group of trackers, skipping the units in ``done``.

    Returns the protocol's seconds at the group's frame rate.  Only the
    session's Arm, Camera and ground truth are used, so a hardware session
    can stand in for the twin's.
    """
    intrinsics = {s: spec.mode(s, group.sizes[s]).intrinsics for s in group.streams}
    session: Session = backend.session(group, intrinsics, scenario)
    try:
        return _run_units(group, index, scenario, writer, progress, done, session, intrinsics)
    finally:
        session.close()


def _run_units(group, index, scenario, writer, progress, done, session, intrinsics) -> float:
    arm = session.arm
    trackers = {r.name: create(r.name, r.config()) for r in group.runs}
    report = {name: t.report_stream for name, t in trackers.items()}
    seeds = np.random.SeedSequence(scenario.seed, spawn_key=(index,)).spawn(
        len(unit_keys(group, scenario))
    )
    protocol_s, unit, clock, previous = 0.0, 0, 0.0, HOME

    def begin(key: str, phase: str, config: str) -> Camera | None:
        """Canonical start of a unit; None when it was recorded before a resume."""
        nonlocal unit
        rng = np.random.default_rng(seeds[unit])
        unit += 1
        if key in done:
            return None
        session.begin_unit(previous, clock, phase, config)
        for t in trackers.values():
            t.reset()
        return session.camera(rng)

    def capture(camera: Camera, phase: str, config: str, k: int) -> None:
        frames = camera.read()
        gts = {s: session.ground_truth(s) for s in set(report.values())}
        for name, tracker in trackers.items():
            e = safe_track(tracker, frames, report[name])
            gt = gts.get(e.stream) or session.ground_truth(e.stream)
            intr = frames.intrinsics.get(e.stream) or intrinsics[e.stream]
            writer.row(_row(name, phase, config, k, frames.timestamp, e, gt, tracker.model, intr))

    def tick(label: str, k: int, n: int, start: float) -> None:
        if progress:
            progress(f"{group.label} {label}", k, n, k / max(time.perf_counter() - start, 1e-9))

    if "static" in scenario.phases:
        n = scenario.static.frames
        for c in scenario.static.configurations:
            key = f"{group.label}/static/{c.name}"
            camera = begin(key, "static", c.name)
            if camera is not None:
                with camera:
                    arm.move_to(c.q)
                    start = time.perf_counter()
                    for k in range(n):
                        capture(camera, "static", c.name, k)
                        if k % 10 == 9 or k == n - 1:
                            tick(f"static {c.name}", k + 1, n, start)
                writer.unit_done(key)
                protocol_s += n / group.fps
            clock += n / group.fps + UNIT_ALLOWANCE_S
            previous = c.q
    if "dynamic" in scenario.phases:
        dyn = scenario.dynamic
        key = f"{group.label}/dynamic"
        camera = begin(key, "dynamic", "loop")
        if camera is not None:
            path_q = dyn.joint_path()
            trajectory = dyn.trajectory(tooltip_arc(group.tool, path_q), path_q)
            for name in trackers:
                writer.save_path(
                    name, programmed_path(group.tool, report[name], trajectory, intrinsics)
                )
            with camera:
                arm.follow(trajectory)
                k, start = 0, time.perf_counter()
                expected = int(dyn.duration * group.fps)
                while arm.state().moving:
                    try:
                        capture(camera, "dynamic", "loop", k)
                    except StreamEnded:  # a played-back recording ran out: the loop ends
                        break
                    k += 1
                    if k % 10 == 0:
                        tick("dynamic", min(k, expected), expected, start)
                arm.wait()
                tick("dynamic", k, k, start)
            writer.unit_done(key)
            protocol_s += dyn.duration
    return protocol_s


def run_bench(
    scenario: BenchScenario,
    out: Path,
    progress: Progress | None = None,
    resume: bool = False,
    source: dict | None = None,
    backend: Backend | None = None,
) -> dict:
    """Run ``scenario`` on ``backend`` (default the twin) into ``out``; returns the run metadata.

    ``resume``: continue the stopped run in ``out``, keeping its completed units.
    """
    backend = backend or SimBackend()
    spec = load_camera_spec()
    groups = group_trackers(scenario)
    if resume:
        writer = RunWriter.resume(out, scenario.id)
    else:
        writer = RunWriter(
            out,
            {
                "scenario": scenario.id,
                **(source or {}),
                "description": scenario.description,
                "seed": scenario.seed,
                "backend": backend.name,
                "backend_info": backend.describe(),
                "phases": list(scenario.phases),
                "reference": scenario.reference,
                "gt": {
                    "s": list(scenario.gt.s),
                    "u_ref": scenario.gt.u_ref,
                    "k": scenario.gt.k,
                    "n": scenario.gt.n,
                },
                "trackers": {
                    r.name: {
                        "tool": r.tool,
                        "fps": r.fps,
                        "emitter": r.emitter,
                        "settings": {k: repr(v) for k, v in vars(r.config()).items()},
                    }
                    for r in scenario.trackers
                },
                "versions": versions(),
                "git": git_revision(),
                "machine": machine(),
                "groups": {r.name: g.label for g in groups for r in g.runs},
                "completed_units": [],
            },
        )
    done = set(writer.metadata.get("completed_units", []))
    # A resumed run adds this session's wall and protocol time to the earlier ones.
    earlier_wall = writer.metadata.get("wall_s", 0.0)
    protocol_s = writer.metadata.get("protocol_s", 0.0)
    wall_start, status = time.perf_counter(), "complete"
    try:
        for index, group in enumerate(groups):
            protocol_s += _run_group(group, index, scenario, writer, spec, progress, done, backend)
    except KeyboardInterrupt:
        status = "interrupted"
        raise
    except Exception as e:  # the rig failed mid-run: what was recorded is kept
        status = "failed"
        writer.metadata["error"] = f"{type(e).__name__}: {e}"
        raise
    finally:
        wall = earlier_wall + time.perf_counter() - wall_start
        writer.close(
            status,
            wall_s=wall,
            protocol_s=protocol_s,
            real_time_factor=protocol_s / wall if wall else None,
            backend_info=backend.describe(),
        )
    return writer.metadata
