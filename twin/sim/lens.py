"""The colour lens's residual radial distortion, rendered by a remap.

MuJoCo renders an ideal pinhole; a real lens bends rays by ``k1`` (Brown-
Conrady radial term).  The unit reports zero coefficients (docs/camera.md), so
trackers that trust its calibration see the distortion as a pose error.
For each pixel of the distorted image the remap looks up where its ray lands
in the pinhole image, computed once per camera.
"""

from __future__ import annotations

from functools import cache

import cv2
import numpy as np

from twin.interfaces import Intrinsics


class LensDistortion:
    """Pinhole image (``intr``) to the image of a lens with radial ``k1``."""

    def __init__(self, intr: Intrinsics, k1: float) -> None:
        self.intr, self.k1 = intr, k1
        h, w = intr.height, intr.width
        u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        distorted = np.stack([u.ravel(), v.ravel()], axis=1).reshape(-1, 1, 2)
        dist = np.array([k1, 0.0, 0.0, 0.0, 0.0])
        # undistortPoints inverts the lens model: distorted pixel -> ideal pixel
        ideal = cv2.undistortPoints(distorted, intr.K, dist, P=intr.K).reshape(h, w, 2)
        self._map = cv2.convertMaps(
            ideal[..., 0].astype(np.float32), ideal[..., 1].astype(np.float32), cv2.CV_16SC2
        )

    def apply(self, image: np.ndarray) -> np.ndarray:
        """The distorted image of a rendered (pinhole) one."""
        return cv2.remap(image, *self._map, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)

    def distort(self, uv_ideal: np.ndarray) -> np.ndarray:
        """Where ideal (pinhole) pixels appear in the distorted image: Nx2 px."""
        i = self.intr
        x = (np.asarray(uv_ideal, float) - [i.cx, i.cy]) / [i.fx, i.fy]
        r2 = np.sum(x * x, axis=1, keepdims=True)
        return x * (1 + self.k1 * r2) * [i.fx, i.fy] + [i.cx, i.cy]


@cache
def lens_for(intr: Intrinsics, k1: float) -> LensDistortion:
    """The (cached) remap of a camera: each unit of a run opens a new SimCamera, and
    the map of a 1080p image costs about a second to build."""
    return LensDistortion(intr, k1)
