"""The RealSense D435i (the ``Camera`` protocol) over pyrealsense2: live from a
device serial number, or played back from a ``.db3`` recording (the same
class; the source decides).  Intrinsics, extrinsics and the depth scale are
read from the device or the recording into each ``FrameSet``; depth is the
device's own (ir1 frame, Z16).  Timestamps are the device clock in seconds.

``record_framesets`` pushes FrameSets (e.g. the twin's) through a
librealsense ``software_device`` into a ``.db3``, so the playback path is
exercised without hardware.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np

from twin.interfaces import CameraContext, FrameSet, Intrinsics

try:
    import pyrealsense2 as rs
except ImportError:  # pragma: no cover - the hardware extra is missing
    rs = None

STREAM_KIND = {
    "color": ("color", 0),
    "ir1": ("infrared", 1),
    "ir2": ("infrared", 2),
    "depth": ("depth", 0),
}


def _require() -> None:
    if rs is None:
        raise ImportError('the RealSense backend needs pyrealsense2: pip install ".[hardware]"')


def _intrinsics(p) -> Intrinsics:
    i = p.as_video_stream_profile().get_intrinsics()
    model = {
        "distortion.brown_conrady": "brown_conrady",
        "distortion.inverse_brown_conrady": "inverse_brown_conrady",
    }
    return Intrinsics(
        i.width,
        i.height,
        i.fx,
        i.fy,
        i.ppx,
        i.ppy,
        model.get(str(i.model), "brown_conrady"),
        tuple(i.coeffs),
    )


def _T(e) -> np.ndarray:
    """4x4 from librealsense extrinsics (column-major rotation)."""
    T = np.eye(4)
    T[:3, :3] = np.asarray(e.rotation).reshape(3, 3).T
    T[:3, 3] = e.translation
    return T


class RealSenseCamera(CameraContext):
    """A D435i from ``source``: a serial number (live) or a ``.db3`` path (playback)."""

    def __init__(self, source: str, streams: tuple[str, ...] = ("color", "depth")) -> None:
        _require()
        self.source, self.streams = source, tuple(streams)
        self._playback = str(source).endswith(".db3")
        if self._playback and not Path(source).exists():
            raise FileNotFoundError(f"recording {source}: no such file")
        self._pipeline = None
        self.dropped = 0
        self._last_number = None
        self.intrinsics: dict[str, Intrinsics] = {}

    def start(self) -> None:
        cfg = rs.config()
        if self._playback:
            cfg.enable_device_from_file(str(self.source), repeat_playback=False)
        else:
            cfg.enable_device(str(self.source))
            for s in self.streams:
                kind, index = STREAM_KIND[s]
                if index:
                    cfg.enable_stream(getattr(rs.stream, kind), index)
                else:
                    cfg.enable_stream(getattr(rs.stream, kind))
        self._pipeline = rs.pipeline()
        profile = self._pipeline.start(cfg)
        if self._playback:
            profile.get_device().as_playback().set_real_time(False)  # every frame, in order
        self._profiles = {}
        for p in profile.get_streams():
            name = {"color": "color", "depth": "depth"}.get(
                p.stream_type().name
            ) or f"ir{p.stream_index()}"
            self._profiles[name] = p
            self.intrinsics[name] = _intrinsics(p)
        missing = [s for s in self.streams if s not in self._profiles]
        if missing:
            has = ", ".join(self._profiles)
            raise ValueError(f"{self.source}: streams {missing} are not recorded (has: {has})")
        depth = self._profiles.get("depth") or self._profiles.get("ir1")
        self._T_depth = {s: _T(self._profiles[s].get_extrinsics_to(depth)) for s in self._profiles}
        sensor = profile.get_device().first_depth_sensor()
        self.depth_scale = sensor.get_depth_scale()

    def read(self, timeout_ms: int = 2000) -> FrameSet:
        """The next frameset; a repeat of the last one (the syncer may hand one out) is skipped."""
        while True:
            frames = self._pipeline.wait_for_frames(timeout_ms)
            if self._last_number is None or frames.get_frame_number() > self._last_number:
                break
        images, stamp = {}, None
        for s in self.streams:
            kind, index = STREAM_KIND[s]
            f = (
                frames.first(getattr(rs.stream, kind))
                if not index
                else frames.get_infrared_frame(index)
            )
            images[s] = np.asanyarray(f.get_data()).copy()
            stamp = f.get_timestamp() / 1000.0
        number = frames.get_frame_number()
        if self._last_number is not None and number > self._last_number + 1:
            self.dropped += number - self._last_number - 1
        self._last_number = number
        return FrameSet(number, stamp, images, {s: self.intrinsics[s] for s in self.streams},
                        self._T_depth, self.depth_scale)  # fmt: skip

    def stop(self) -> None:
        if self._pipeline is not None:
            self._pipeline.stop()
            self._pipeline = None


def record_framesets(
    path: str | Path, framesets: Iterable[FrameSet], streams: tuple[str, ...]
) -> int:
    """Write FrameSets to a ``.db3`` through a librealsense software device; returns the count."""
    _require()
    path = str(path)
    if not path.endswith(".db3"):
        raise ValueError(
            f"recording {path}: librealsense writes rosbag2, the name must end in .db3"
        )
    framesets = list(framesets)
    first = framesets[0]
    dev = rs.software_device()
    depth_sensor = dev.add_sensor("Depth")
    color_sensor = dev.add_sensor("Color")
    profiles, sensors = {}, {}
    for uid, s in enumerate(streams):
        intr = first.intrinsics[s]
        vs = rs.video_stream()
        kind, index = STREAM_KIND[s]
        vs.type = getattr(rs.stream, kind)
        vs.index = index
        vs.uid = uid + 1
        vs.width, vs.height, vs.fps = intr.width, intr.height, 30
        vs.bpp = {"color": 3, "depth": 2}.get(s, 1)
        vs.fmt = {"color": rs.format.rgb8, "depth": rs.format.z16}.get(s, rs.format.y8)
        i = rs.intrinsics()
        i.width, i.height, i.fx, i.fy, i.ppx, i.ppy = (
            intr.width,
            intr.height,
            intr.fx,
            intr.fy,
            intr.cx,
            intr.cy,
        )
        i.model = rs.distortion.brown_conrady
        i.coeffs = list(intr.coeffs)
        vs.intrinsics = i
        sensor = color_sensor if s == "color" else depth_sensor
        profiles[s] = sensor.add_video_stream(vs)
        sensors[s] = sensor
    depth_sensor.add_read_only_option(rs.option.depth_units, float(first.depth_scale))
    ref = "depth" if "depth" in streams else streams[0]
    for s in streams:
        if s != ref:
            T = first.T(s, ref)
            e = rs.extrinsics()
            e.rotation = T[:3, :3].T.reshape(-1).tolist()
            e.translation = T[:3, 3].tolist()
            profiles[ref].register_extrinsics_to(profiles[s], e)
    dev.create_matcher(rs.matchers.dlr_c)
    recorder = rs.recorder(path, dev)
    by_sensor: dict = {}
    for s in streams:
        by_sensor.setdefault(id(sensors[s]), (sensors[s], []))[1].append(profiles[s])
    for sensor, ps in by_sensor.values():
        sensor.open(ps)
        sensor.start(lambda f: None)
    count = 0
    # librealsense may drop the first frameset: push a warm-up one second earlier.
    warm_up = [(0, first.timestamp - 1.0, first)]
    for k, ts, fs in warm_up + [(k + 1, f.timestamp, f) for k, f in enumerate(framesets)]:
        for s in streams:
            img = np.ascontiguousarray(fs.image(s))
            f = rs.software_video_frame()
            f.pixels = img
            f.stride = img.shape[1] * img.itemsize * (3 if img.ndim == 3 else 1)
            f.bpp = img.itemsize * (3 if img.ndim == 3 else 1)
            f.timestamp = ts * 1000.0
            f.domain = rs.timestamp_domain.hardware_clock
            f.frame_number = k
            f.profile = profiles[s].as_video_stream_profile()
            sensors[s].on_video_frame(f)
        count += 1
    for sensor, _ in by_sensor.values():
        sensor.stop()
        sensor.close()
    del recorder
    return count - 1
