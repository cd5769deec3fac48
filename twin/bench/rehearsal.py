"""A hardware run rehearsed on the twin (``twin hw rehearse``): the scenario
runs on the simulated rig as usual, and what the real rig would hand the
hardware backend is written beside it: every camera frame to a ``.db3``
(through librealsense's software device) and the GT of each static
configuration to a GT file in the format ``twin gt fit`` writes.

``twin bench --backend hardware --camera <that .db3> --gt <that file>`` with
the arm emulator then exercises the whole hardware path, and its poses can
be compared with the twin run's (``twin compare``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from twin.backend import CaptureGroup, SessionSettings
from twin.bench.board_twin import BoardTwinBackend
from twin.bench.capture import Progress
from twin.bench.plan import RunPlan
from twin.bench.runner import run_bench
from twin.config import ConfigError
from twin.gt_file import entry, new_gt_file
from twin.interfaces import STREAMS, CameraWrapper, FrameSet
from twin.output import write_json
from twin.sim.backend import SimBackend, SimSession


class _RecordedCamera(CameraWrapper):
    """A SimCamera whose every frameset is also written to the recorder."""

    def __init__(self, camera, recorder, on_first_read) -> None:
        super().__init__(camera)
        self._recorder, self._on_first_read = recorder, on_first_read

    def read(self) -> FrameSet:
        frames = self.camera.read()
        self._on_first_read()
        self._recorder.write(frames)
        return frames


class _RecordingSession:
    """A session of the twin (or of the twin driven by the simulated board), recording
    its frames and each static configuration's GT."""

    def __init__(self, inner: SimSession, backend: RecordingBackend) -> None:
        self.inner, self.backend = inner, backend
        self.arm, self.rig, self.group = inner.arm, inner.rig, inner.group
        self._pending: str | None = None

    def begin_unit(self, previous_q, clock: float, phase: str, config: str) -> None:
        self.inner.begin_unit(previous_q, clock, phase, config)
        self._pending = config if phase == "static" else None

    def camera(self, rng: np.random.Generator) -> _RecordedCamera:
        return _RecordedCamera(self.inner.camera(rng), self.backend.recorder(self.group),
                               self._gt)  # fmt: skip

    def ground_truth(self, stream: str):
        return self.inner.ground_truth(stream)

    def close(self) -> None:
        self.inner.close()

    def _gt(self) -> None:
        """At a static configuration's first frame (the arm has settled): its GT, every lens."""
        if self._pending is None:
            return
        lenses = {}
        for s in STREAMS:
            gt = self.rig.ground_truth(s)
            lenses[s] = entry(gt.T_L_T, gt.T_L_W, gt.T_W_T)
        self.backend.gt_file["configurations"][self._pending] = lenses
        self._pending = None


class RecordingBackend:
    """The twin, also recording the camera to ``recording`` and the GT to ``gt_file``;
    with ``board`` (a started BoardTwinBackend), the twin driven by the firmware on
    the simulated board."""

    def __init__(self, recording: Path, board: BoardTwinBackend | None = None) -> None:
        self.twin = SimBackend()
        self.board = board
        self.name = board.name if board is not None else self.twin.name
        self.recording = Path(recording)
        self.gt_file = new_gt_file()
        self._recorder = None

    @property
    def limits(self):
        return (self.board or self.twin).limits

    def recorder(self, group: CaptureGroup):
        if self._recorder is None:
            from twin.hardware.realsense import SoftwareRecorder

            self._recorder = SoftwareRecorder(self.recording, group.streams, group.fps)
        return self._recorder

    def session(self, group: CaptureGroup, intrinsics: dict,
                settings: SessionSettings) -> _RecordingSession:  # fmt: skip
        if self.board is not None:
            inner = self.board.session(group, intrinsics, settings)
        else:  # the ideal twin, whatever the scenario's realism: the recording's GT is exact
            inner = SimSession(group, intrinsics, settings.camera, settings.sensor)
        return _RecordingSession(inner, self)

    def describe(self) -> dict:
        return (self.board or self.twin).describe()

    def close(self) -> int:
        """Finish the recording; returns the framesets written."""
        if self._recorder is None:
            return 0
        self._recorder.close()
        return self._recorder.count


def check_rehearsal(plan: RunPlan) -> RunPlan:
    """``plan``; ConfigError unless its trackers share one tool and camera setting
    (one recording)."""
    groups = plan.capture_groups
    if len(groups) != 1:
        raise ConfigError(
            "a rehearsal records one camera setting and one tool: pick trackers that share them "
            f"with --trackers (these form {len(groups)}: {', '.join(g.label for g in groups)})"
        )
    return plan


def rehearse(
    plan: RunPlan,
    out: Path,
    progress: Progress | None = None,
    board: BoardTwinBackend | None = None,
) -> dict:
    """Run ``plan`` (planned on ``board``'s limits when given) on the twin (driven by
    ``board``, a started BoardTwinBackend, when given) into ``out/sim``; write
    ``out/camera.db3`` and ``out/gt.json``.  Returns the twin run's metadata with the
    recording's paths."""
    check_rehearsal(plan)
    backend = RecordingBackend(out / "camera.db3", board)
    try:
        meta = run_bench(plan, out / "sim", progress, backend=backend)
    finally:
        count = backend.close()
        write_json(out / "gt.json", backend.gt_file, out)
    return {**meta, "recording": str(backend.recording), "framesets": count}
