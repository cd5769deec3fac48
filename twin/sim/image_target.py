"""The planar image target printed on the image-target tool (paper's method 1).

The paper generated its target with an image generator; the twin ships a
procedural one instead: deterministic, feature-rich at several scales
(corners and blobs for ORB/SIFT) and without repeated structure, so a
homography is unambiguous.  ``python -m twin.sim.image_target`` rewrites
``models/tools/image_target/target.png``.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from twin.tools import ToolModel, get_tool

#: Printed size of the target on the tool plate, metres (width, height).
TARGET_SIZE_M = (0.120, 0.080)
#: Pixels of the shipped texture (10 px per mm).
TARGET_SIZE_PX = (1200, 800)
#: The pattern is fixed: the seed is part of the target's definition.
TARGET_SEED = 20240611


def generate_image_target(
    size_px: tuple[int, int] = TARGET_SIZE_PX, seed: int = TARGET_SEED, fiducials: bool = True
) -> np.ndarray:
    """Return the target as an HxWx3 uint8 RGB image; without ``fiducials``, the
    texture alone (no border, no ArUco markers: a label that wraps round)."""
    width, height = size_px
    rng = np.random.default_rng(seed)
    img = np.full((height, width, 3), 235, np.uint8)
    # Large soft colour fields, then shapes from coarse to fine.
    for scale, count in ((220, 14), (90, 60), (35, 220), (12, 500)):
        for _ in range(count):
            colour = tuple(int(c) for c in rng.integers(0, 256, 3))
            centre = (int(rng.integers(0, width)), int(rng.integers(0, height)))
            size = max(2, int(rng.normal(scale, scale / 3)))
            kind = rng.integers(0, 3)
            if kind == 0:
                cv2.circle(img, centre, size // 2, colour, -1, cv2.LINE_AA)
            elif kind == 1:
                angle = float(rng.uniform(0, 180))
                box = cv2.boxPoints((centre, (size, size * rng.uniform(0.3, 1.0)), angle))
                cv2.fillConvexPoly(img, box.astype(np.int32), colour, cv2.LINE_AA)
            else:
                pts = rng.normal(0, size / 2, (3, 2)) + np.array(centre)
                cv2.fillConvexPoly(img, pts.astype(np.int32), colour, cv2.LINE_AA)
    if not fiducials:
        return img
    # A dark border gives strong straight edges at the target's outline.
    cv2.rectangle(img, (0, 0), (width - 1, height - 1), (20, 20, 20), 12)
    draw_aruco(img)
    return img


def draw_aruco(img: np.ndarray) -> None:
    """Print the ArUco markers of the tool model, each on a white quiet zone."""
    model = ToolModel.named("image-target")
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, model.aruco_dictionary))
    for marker_id, left, top, side in model.aruco_markers:
        quiet = side // 5
        cv2.rectangle(
            img,
            (left - quiet, top - quiet),
            (left + side + quiet, top + side + quiet),
            (255, 255, 255),
            -1,
        )
        tag = cv2.aruco.generateImageMarker(dictionary, int(marker_id), int(side))
        img[top : top + side, left : left + side] = tag[:, :, None]


def target_path() -> Path:
    """Path of the shipped texture."""
    return get_tool("image-target").model.target_image


def main() -> None:
    """Write the shipped texture."""
    cv2.imwrite(str(target_path()), cv2.cvtColor(generate_image_target(), cv2.COLOR_RGB2BGR))


if __name__ == "__main__":
    main()
