"""Depth as a stereo camera computes it, to compare with the disparity model
of ``twin/sim/sensor.py``: OpenCV's semi-global block matcher (Hirschmueller
2008) in place of the D4 ASIC's, on the IR pair of a flat wall lit by the
projector's dots (drawn as ``twin/sim/projector.py`` draws them, the wall's
intersection with each dot's ray found in closed form) or, in the rig
(``[sensor.depth] source = "matcher"``), on the rendered pair brought to the
depth mode's pixels.  Metres, the depth (= ir1) optical frame; the pair is
rectified, ir2 at +B along x.
"""

from __future__ import annotations

import cv2
import numpy as np

from twin.camera_spec import CameraSpec
from twin.interfaces import Intrinsics
from twin.sim.projector import dot_brightness, pattern_directions, splat
from twin.sim.sensor import ImageNoiser, fb_over

#: The matte wall's brightness under the lab's dim near-infrared light, DN.
WALL_AMBIENT_DN = 10.0
#: Most the auto exposure raises the signal over its 0.5 m setting (4 -> 33 ms).
MAX_AUTO_EXPOSURE = 8.0
#: SD of the imagers' point-spread function, px: a dot covers a few pixels.
DOT_PSF_PX = 0.7
#: Least texture (sum of squared horizontal gradients, DN^2) under a window for
#: :func:`geometric_subpixel` to refine its match: one 1-DN step in one pixel.
MIN_TEXTURE_DN2 = 0.25
#: How far (px) a window's true disparity may lie from SGBM's whole pixel and count
#: as the surface it matched: its lock (half a pixel) and a surface curving or
#: slanting by up to a pixel under the window.
SURFACE_PX = 1.5
#: The D435's disparity search (126 px), rounded up to OpenCV's multiple of 16.
DISPARITIES = 128


def wall_normal(tilt_deg: float) -> np.ndarray:
    """The wall's unit normal in the optical frame, turned ``tilt_deg`` about the vertical."""
    t = np.radians(tilt_deg)
    return np.array([-np.sin(t), 0.0, np.cos(t)])


def wall_ir_pair(
    intr: Intrinsics,
    spec: CameraSpec,
    distance: float,
    tilt_deg: float,
    noiser: ImageNoiser,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """The (ir1, ir2) uint8 images of a wall through (0, 0, distance) under the dots,
    through the imagers' ``noiser`` (one per test: its bank of normals is drawn once)."""
    n = wall_normal(tilt_deg)
    T_proj = spec.T_depth_lens["projector"]
    origin = T_proj[:3, 3]
    rays = pattern_directions(spec.projector_dots, spec.projector_fov_deg, spec.projector_seed)
    rays = rays @ T_proj[:3, :3].T
    reach = (distance * n[2] - n @ origin) / (rays @ n)
    hits = origin + rays[reach > 0] * reach[reach > 0, None]
    dn = dot_brightness(np.linalg.norm(hits - origin, axis=1))
    images = []
    for stream in ("ir1", "ir2"):
        lens = spec.T_depth_lens[stream]
        p = (hits - lens[:3, 3]) @ lens[:3, :3]
        base = np.full((intr.height, intr.width), WALL_AMBIENT_DN, np.uint8)
        image = splat(base, intr.project(p), dn)
        image = cv2.GaussianBlur(image, (0, 0), DOT_PSF_PX)
        images.append(noiser.apply(image, rng))
    return images[0], images[1]


def to_mode(image: np.ndarray, source: Intrinsics, target: Intrinsics) -> np.ndarray:
    """``image`` taken with pinhole ``source`` as a camera at the same place with
    ``target`` sees it: scaled by the focal ratio about the principal points (the
    D435i's 848x480 depth is its 1280x800 IR cropped to 1280x720 and scaled by
    0.6625).  Bilinear, after a blur that keeps a downscale from aliasing."""
    sx, sy = target.fx / source.fx, target.fy / source.fy
    if min(sx, sy) < 1:
        # a box of 1/s source px is averaged into one target px; its SD is ~0.3/s
        image = cv2.GaussianBlur(image, (0, 0), 0.3 / sx, sigmaY=0.3 / sy)
    warp = np.array([[sx, 0.0, target.cx - sx * source.cx], [0.0, sy, target.cy - sy * source.cy]])
    return cv2.warpAffine(image, warp, (target.width, target.height), flags=cv2.INTER_LINEAR)


def auto_exposure(distance: float) -> float:
    """The signal's gain that keeps the dots as bright as at 0.5 m (they dim as 1/Z^2)."""
    return float(min((distance / 0.5) ** 2, MAX_AUTO_EXPOSURE))


def matched_disparity(left: np.ndarray, right: np.ndarray, window_px: int = 9) -> np.ndarray:
    """Disparity (float32, px; 0 = no match) of a rectified uint8 pair.  Matches
    that are not unique, or fall in small speckles, are dropped.  SGBM's 3-way
    variant: its costs aggregated along fewer paths, at about half the time of
    the full 5-path SGBM (~60 ms at 848x480 here), much alike in its matches."""
    matcher = cv2.StereoSGBM_create(
        minDisparity=0, numDisparities=DISPARITIES, blockSize=window_px,
        P1=8 * window_px**2, P2=32 * window_px**2, disp12MaxDiff=1, uniquenessRatio=10,
        speckleWindowSize=100, speckleRange=2, mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY,
    )  # fmt: skip
    disparity = matcher.compute(left, right).astype(np.float32) / 16.0  # 1/16 px fixed point
    return np.where(disparity > 0, disparity, 0).astype(np.float32)


def matched_depth(
    left: np.ndarray,
    right: np.ndarray,
    fb: float,
    window_px: int = 9,
    true_disparity: np.ndarray | None = None,
) -> np.ndarray:
    """Metric depth (float32, m; 0 = no match) of a rectified pair, ``fb`` = f * B in
    px m: SGBM's disparity, its fraction of a pixel refined to ``true_disparity``
    (px, :func:`geometric_subpixel`) where one is given."""
    disparity = matched_disparity(left, right, window_px)
    if true_disparity is not None:
        disparity = geometric_subpixel(disparity, true_disparity, left, window_px)
    return fb_over(fb, disparity, disparity > 0)


def geometric_subpixel(
    disparity: np.ndarray, true_disparity: np.ndarray, left: np.ndarray, window_px: int
) -> np.ndarray:
    """SGBM's ``disparity`` (px) with its fraction of a pixel taken from the scene's
    geometry, where SGBM matched right.

    On the projector's sparse dots SGBM's Birchfield-Tomasi cost is flat within
    half a pixel of a match, so its disparity locks to whole pixels (up to 0.4 px
    off on a wall; 2-4 % of the depth at 2-3 m), where the D4 refines its matches
    to 1/32 px.  A window matcher that refines its match finds, to first order,
    the mean of the true disparities ``true_disparity`` (px, 0 = nothing) of the
    surface it matched, under its ``window_px`` window, weighted by the texture's
    energy there (the left image's squared horizontal gradient, at least
    ``MIN_TEXTURE_DN2``), as one Lucas-Kanade step solves it: the window's pixels
    within ``SURFACE_PX`` of SGBM's whole pixel count, another surface's (a sphere's
    background) do not; a window with no texture, the pixel's own.  That replaces
    SGBM's value wherever it lies within one pixel of it.  SGBM's mismatches
    (further off), its holes and its extent at edges stay as it made them; the
    D4's own subpixel error is then the disparity noise model's.
    """
    weight = cv2.Sobel(left.astype(np.float32), cv2.CV_32F, 1, 0, ksize=1, scale=0.5) ** 2
    true = true_disparity.astype(np.float32)
    weight = np.where(true > 0, weight, 0).astype(np.float32)
    out = disparity.astype(np.float32, copy=True)
    whole = np.rint(disparity).astype(np.int32)
    matched = (disparity > 0) & (true > 0)
    half = window_px // 2
    for level in np.unique(whole[matched]):
        at = matched & (whole == level)
        rows, cols = np.flatnonzero(at.any(axis=1)), np.flatnonzero(at.any(axis=0))
        box = np.s_[max(rows[0] - half, 0) : rows[-1] + half + 1,
                    max(cols[0] - half, 0) : cols[-1] + half + 1]  # fmt: skip
        w = np.where(np.abs(true[box] - level) <= SURFACE_PX, weight[box], 0).astype(np.float32)
        energy = cv2.boxFilter(w, -1, (window_px, window_px), normalize=False)
        summed = cv2.boxFilter(w * true[box], -1, (window_px, window_px), normalize=False)
        textured = energy >= MIN_TEXTURE_DN2
        # a window with no texture is matched by the costs SGBM carries in from its
        # neighbours along the scene's surface: there, the pixel's own disparity
        mean = np.where(textured, summed / np.where(textured, energy, 1), true[box])
        right = at[box] & (np.abs(disparity[box] - mean) <= 1.0)
        out[box][right] = mean[right]
    return out
