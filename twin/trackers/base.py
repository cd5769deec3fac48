"""The Tracker interface, its result, and the registry of tracking methods.

A tracker turns a FrameSet into a ToolEstimate: the pose ``T_L_T`` of the
tool frame T in the lens frame L of the stream it reports in (metres), or no
pose and the reason.  It never sees ground truth, and it never raises on a
frame: a frame without the tool is a result.

The contract, kept here for every method (:meth:`TrackerBase.track`): a
malformed frame (a missing, empty or wrongly typed image, an image that does
not match its intrinsics, non-finite intrinsics, extrinsics or timestamp) is
a miss with its reason, before the method sees it; whatever the method
raises is a miss with the exception named; "detected" means a finite rigid
pose, or it is a miss too.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import Protocol

import numpy as np

from twin.interfaces import FrameSet, MissingStreamError
from twin.tools import ToolModel


@dataclass(frozen=True)
class ToolEstimate:
    """One frame's tracking result.

    ``T_L_T`` (4x4, m) or None with ``reason``; ``stream`` is the lens frame
    L; ``image_points`` (N, 2) px of the detected markers in model order
    (NaN for a marker not found), ``points_L`` (N, 3) m where the method
    measures markers in 3D; ``fre`` (m) for 3D fits, ``reprojection_px`` for
    PnP; ``track_ms`` the wall time of ``track``.
    """

    stream: str
    T_L_T: np.ndarray | None = None
    reason: str = ""
    image_points: np.ndarray | None = None
    points_L: np.ndarray | None = None
    fre: float | None = None
    reprojection_px: float | None = None
    n_markers: int = 0
    track_ms: float = 0.0
    extra: dict = field(default_factory=dict)

    @property
    def detected(self) -> bool:
        return self.T_L_T is not None

    def tip_L(self, model: ToolModel) -> np.ndarray | None:
        """The estimated tooltip in L, or None without a pose."""
        if self.T_L_T is None:
            return None
        return self.T_L_T[:3, :3] @ model.tip + self.T_L_T[:3, 3]


class Tracker(Protocol):
    """A tracking method: ``track(frames) -> ToolEstimate``, never raising."""

    name: str
    tool: str
    streams: tuple[str, ...]

    def track(self, frames: FrameSet) -> ToolEstimate: ...

    def reset(self) -> None:
        """Forget frame-to-frame state (between configurations or runs)."""
        ...


#: Each stream's image: its dtype and number of channels (None: a plain HxW image).
IMAGE_KINDS = {
    "color": (np.uint8, 3),
    "ir1": (np.uint8, None),
    "ir2": (np.uint8, None),
    "depth": (np.uint16, None),
}


def frame_problem(frames: FrameSet, streams: tuple[str, ...]) -> str:
    """Why ``frames`` cannot be tracked on ``streams`` ("" when it can)."""
    if not isinstance(frames, FrameSet):
        return f"not a FrameSet: {type(frames).__name__}"
    if not np.isfinite(frames.timestamp):
        return f"timestamp = {frames.timestamp}: expected a finite time in s"
    for s in streams:
        img = frames.image(s)
        dtype, channels = IMAGE_KINDS[s]
        shape = "HxW" if channels is None else f"HxWx{channels}"
        if not isinstance(img, np.ndarray):
            return f"stream {s!r}: the image is {type(img).__name__}, expected an array"
        ok_shape = img.ndim == 2 if channels is None else img.ndim == 3 and img.shape[2] == channels
        if img.dtype != dtype or not ok_shape:
            return f"stream {s!r}: image {img.dtype} {img.shape}, expected {shape} {dtype.__name__}"
        intr = frames.intrinsics[s]
        values = (intr.fx, intr.fy, intr.cx, intr.cy, *intr.coeffs)
        if not (np.all(np.isfinite(values)) and intr.fx > 0 and intr.fy > 0):
            return f"stream {s!r}: intrinsics fx, fy, cx, cy = {values[:4]}: expected finite, f > 0"
        if img.shape[:2] != (intr.height, intr.width):
            return (
                f"stream {s!r}: image {img.shape[1]}x{img.shape[0]} does not match its "
                f"intrinsics {intr.width}x{intr.height}"
            )
        T = frames.T_depth_stream.get(s)
        if T is not None and not is_rigid(T):
            return f"stream {s!r}: its extrinsics are not a finite rigid transform"
    if "depth" in streams and not (np.isfinite(frames.depth_scale) and frames.depth_scale > 0):
        return f"depth_scale = {frames.depth_scale}: expected a finite scale > 0 m"
    return ""


def is_rigid(T: object, tol: float = 1e-6) -> bool:
    """Whether ``T`` is a finite 4x4 rigid transform (rotation with det +1)."""
    T = np.asarray(T)
    if T.shape != (4, 4) or not np.issubdtype(T.dtype, np.number) or not np.isfinite(T).all():
        return False
    R = T[:3, :3]
    return bool(
        np.allclose(R.T @ R, np.eye(3), atol=tol)
        and abs(np.linalg.det(R) - 1.0) < tol
        and np.allclose(T[3], (0.0, 0.0, 0.0, 1.0), atol=tol)
    )


class TrackerBase(ABC):
    """Shared plumbing: timing, the frame checks, exceptions turned into results."""

    name = ""
    tool = ""
    streams: tuple[str, ...] = ()
    report_stream = ""

    def track(self, frames: FrameSet) -> ToolEstimate:
        start = time.perf_counter()
        try:
            problem = frame_problem(frames, self.streams)
            if problem:
                estimate = ToolEstimate(self.report_stream, reason=f"bad frame: {problem}")
            else:
                estimate = self._track(frames)
                if estimate.detected and not is_rigid(estimate.T_L_T):
                    estimate = ToolEstimate(
                        estimate.stream, reason="failed: the pose is not finite and rigid"
                    )
        except MissingStreamError as e:
            estimate = ToolEstimate(self.report_stream, reason=f"missing stream: {e}")
        except (ValueError, np.linalg.LinAlgError) as e:  # a degenerate frame
            estimate = ToolEstimate(self.report_stream, reason=f"failed: {e}")
        except Exception as e:  # the contract: a frame never stops a run
            estimate = ToolEstimate(
                self.report_stream, reason=f"failed: {type(e).__name__}: {e}".strip()
            )
        ms = (time.perf_counter() - start) * 1000.0
        return ToolEstimate(**{**estimate.__dict__, "track_ms": ms})

    @abstractmethod
    def _track(self, frames: FrameSet) -> ToolEstimate:
        """The method itself; may raise ValueError on a degenerate frame."""

    def reset(self) -> None:
        return None


@dataclass(frozen=True)
class Registered:
    """A tracking method in the registry: its class, config class, tool and streams."""

    name: str
    factory: Callable[..., Tracker]
    config: type
    tool: str
    streams: tuple[str, ...]
    description: str
    kinds: tuple[str, ...] = ()

    def tracks(self, marker_kind: str, default_kind: str) -> bool:
        """Whether it tracks a tool of ``marker_kind``: its own tool's kind
        (``default_kind``, another layout of the same markers) or one of ``kinds``."""
        return marker_kind == default_kind or marker_kind in self.kinds


REGISTRY: dict[str, Registered] = {}


def register(
    name: str, config: type, tool: str, streams: tuple[str, ...], description: str,
    kinds: tuple[str, ...] = (),
):  # fmt: skip
    """Class decorator adding a tracker to the registry under ``name``; it tracks
    ``tool`` and every tool of its marker kind, and tools of the marker ``kinds``."""

    def wrap(cls: type) -> type:
        taken = REGISTRY.get(name)
        where = f"{cls.__module__}.{cls.__qualname__}"
        if taken is not None and where != _origin(taken.factory):
            raise ValueError(f"tracker name {name!r} is taken by {_origin(taken.factory)}")
        cls.name, cls.tool, cls.streams = name, tool, streams
        REGISTRY[name] = Registered(name, cls, config, tool, streams, description, kinds)
        return cls

    return wrap


def _origin(factory: object) -> str:
    return f"{getattr(factory, '__module__', '?')}.{getattr(factory, '__qualname__', '?')}"


def create(name: str, config: object | None = None, model: ToolModel | None = None) -> Tracker:
    """A tracker by name, with its default config and the shipped tool model.

    Importing this module ran the package's face first (``twin/trackers/__init__.py``),
    which registered the shipped methods and the plugins'."""
    if name not in REGISTRY:
        from twin.trackers.plugins import plugin_problems

        raise ValueError(
            f"tracker {name!r} is unknown: expected one of {', '.join(sorted(REGISTRY))}"
            + plugin_problems()
        )
    entry = REGISTRY[name]
    return entry.factory(config or entry.config(), model or ToolModel.named(entry.tool))


def settings(config: object) -> dict:
    """A config dataclass as a plain dict (for `twin trackers` and run metadata)."""
    return {f.name: getattr(config, f.name) for f in fields(config)}
