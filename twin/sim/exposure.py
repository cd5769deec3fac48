"""When each stream of a frameset sees the scene: global-shutter exposures,
the colour camera's rolling shutter and its offset from the stereo pair
(``[realism.motion]``), as sub-frames the renderer draws and the weights that
blend them.  Times in seconds on the device clock, offsets from the start of
the stereo pair's exposure.

A moving tool smears over an exposure; a sub-frame every ``blur_step_px``
of image motion keeps the smear smooth, and a still tool needs one render.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from twin.realism import MotionErrors

#: Near-infrared ambient light relative to the visible lighting (no sunlight,
#: little NIR from the lab's LED lighting): what an IR stream's exposure sees of the
#: scene's light, MuJoCo's look and the path-traced one alike.
IR_AMBIENT = 0.35
#: Most sub-frames per exposure (a fast tool is smeared, not skipped).
MAX_SUBFRAMES = 8


def subframe_count(speed_px_s: float, span_s: float, step_px: float) -> int:
    """Sub-frames for an exposure of ``span_s`` seconds at ``speed_px_s`` px/s."""
    if span_s <= 0 or speed_px_s <= 0:
        return 1
    return int(np.clip(np.ceil(speed_px_s * span_s / step_px), 1, MAX_SUBFRAMES))


@dataclass(frozen=True)
class GlobalExposure:
    """A global shutter open over ``[0, exposure]``: ``n`` equal sub-frames,
    each drawn at the middle of its slot and averaged."""

    exposure: float
    n: int

    def times(self) -> np.ndarray:
        return (np.arange(self.n) + 0.5) * self.exposure / self.n


@dataclass(frozen=True)
class RollingExposure:
    """A rolling shutter of ``rows`` rows starting at ``start``: row ``r`` is
    exposed over ``start + r / rows * readout`` plus ``exposure``.  The span
    from the first row's opening to the last row's closing is cut into ``n``
    slots, each drawn at its middle; a row's pixel is the mean of the slots
    weighted by how long each overlaps the row's exposure."""

    start: float
    readout: float
    exposure: float
    rows: int
    n: int

    @property
    def span(self) -> float:
        return self.readout + self.exposure

    def times(self) -> np.ndarray:
        return self.start + (np.arange(self.n) + 0.5) * self.span / self.n

    def row_weights(self) -> np.ndarray:
        """(n, rows) weights, each row's summing to 1."""
        if self.n == 1:
            return np.ones((1, self.rows), np.float32)
        edges = np.arange(self.n + 1) * self.span / self.n
        opens = np.arange(self.rows) * self.readout / self.rows
        if self.exposure <= 0:  # instantaneous rows: the slot each row falls in
            slot = np.clip(np.searchsorted(edges, opens, side="right") - 1, 0, self.n - 1)
            return (np.arange(self.n)[:, None] == slot[None, :]).astype(np.float32)
        lo = np.maximum(edges[:-1, None], opens[None, :])
        hi = np.minimum(edges[1:, None], opens[None, :] + self.exposure)
        w = np.clip(hi - lo, 0.0, None)
        return (w / w.sum(axis=0, keepdims=True)).astype(np.float32)

    def blend(self, images: list[np.ndarray]) -> np.ndarray:
        """The rolling-shutter image from the sub-frames (uint8, HxW or HxWx3)."""
        if len(images) == 1:
            return images[0]
        w = self.row_weights()
        shape = (self.rows,) + (1,) * (images[0].ndim - 1)
        out = np.zeros(images[0].shape, np.float32)
        term = np.empty(images[0].shape, np.float32)
        for wi, image in zip(w, images, strict=True):
            np.multiply(wi.reshape(shape), image, out=term)
            out += term
        return to_uint8(out)


def to_uint8(image: np.ndarray) -> np.ndarray:
    """A float32 image rounded to the nearest DN (halves to even) and saturated to
    0-255: ``np.clip(np.rint(image), 0, 255).astype(np.uint8)``, bit for bit, at a
    quarter of its cost (OpenCV's saturating conversion)."""
    return cv2.add(image, 0.0, dtype=cv2.CV_8U)


def color_start(motion: MotionErrors, delay: float, rng: np.random.Generator) -> float:
    """When the colour frame's first row opens, after the stereo pair's opening."""
    jitter = float(rng.uniform(0.0, motion.color_jitter_s)) if motion.color_jitter_s else 0.0
    return delay + jitter
