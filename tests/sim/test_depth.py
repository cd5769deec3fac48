"""Depth: exact when the sensor model is off; Intel's RMS when it is on."""

import cv2
import mujoco
import numpy as np
import pytest

from twin.camera_spec import load_camera_spec
from twin.sensor_model import DepthNoise, SensorModel
from twin.sim.camera import SimCamera
from twin.sim.compose import TOOL_PREFIX
from twin.sim.rig import SimRig
from twin.sim.sensor import depth_model, intel_depth_rms
from twin.tools import get_tool

CAMERA_HEIGHT = 0.27  # ir1 above the table, m (models/frame/README.md)
WALL_Z = 1.49  # front face of the lab wall along the optical axis, m


def depth_and_labels(rig: SimRig, sensor: SensorModel):
    cam = SimCamera(rig, streams=("depth",), sensor=sensor)
    with cam:
        z = cam.render_stream("depth").astype(float) * cam.depth_scale
    intr = rig.intrinsics["depth"]
    seg = mujoco.Renderer(rig.model, intr.height, intr.width)
    seg.enable_segmentation_rendering()
    seg.update_scene(rig.data, camera=rig.camera_ids["depth"])
    labels = seg.render()[..., 0]
    seg.close()
    return z, labels, cam.depth_scale


def geom(rig, name):
    return mujoco.mj_name2id(rig.model, mujoco.mjtObj.mjOBJ_GEOM, name)


def inner_plate(rig: SimRig, labels: np.ndarray) -> np.ndarray:
    """The tool plate's pixels at least 4 px inside its silhouette (a 9x9 window)."""
    plate = (labels == geom(rig, TOOL_PREFIX + "plate")).astype(np.uint8)
    return cv2.erode(plate, np.ones((9, 9))).astype(bool)


def matched_without_noise(rig: SimRig) -> dict[str, np.ndarray]:
    """One matched depth frame (m) for each ``matcher_subpixel``, the D4's noise and
    Z16's unit switched down: what is left is the match's own error."""
    out = {}
    for subpixel in ("sgbm", "geometry"):
        depth = DepthNoise(source="matcher", matcher_noise="d4", matcher_subpixel=subpixel,
                           subpixel=1e-6, quantisation=False)  # fmt: skip
        cam = SimCamera(rig, streams=("depth",), emitter=True, sensor=SensorModel(depth=depth))
        with cam:
            out[subpixel] = cam.read().images["depth"].astype(float) * cam.depth_scale
    return out


@pytest.mark.parametrize(
    "sensor",
    [
        SensorModel.exact(),
        SensorModel(
            depth=DepthNoise(
                noise=False, edges=False, occlusion=False, left_band=False, min_z=False
            )
        ),
    ],
    ids=["0.1mm-unit", "1mm-unit"],
)
def test_plane_depth_is_exact(sensor):
    rig = SimRig(get_tool("passive"))
    rig.set_configuration([0.1, 0.2, 0.1])
    z, labels, unit = depth_and_labels(rig, sensor)
    intr = rig.intrinsics["depth"]
    wall = labels == geom(rig, "wall")
    assert wall.sum() > 100_000
    assert np.abs(z[wall] - WALL_Z).max() <= unit / 2 + 1e-6
    v, u = np.nonzero(labels == geom(rig, "table"))
    z_table = CAMERA_HEIGHT * intr.fy / (v - intr.cy)  # ray meets the plane z = 0
    assert np.abs(z[v, u] - z_table).max() <= unit / 2 + 2e-5


def test_sphere_depth_is_exact():
    """Depth inside each sphere's silhouette is the ray's first hit on the true sphere."""
    rig = SimRig(get_tool("passive"))
    rig.set_configuration([0.15, -0.3, 0.2])
    z, labels, unit = depth_and_labels(rig, SensorModel.exact())
    intr = rig.intrinsics["depth"]
    gt = rig.ground_truth("depth")
    r = rig.marker_radius()
    assert r == pytest.approx(0.008)
    for k, g in enumerate(rig.marker_geoms):
        inner = cv2.erode((labels == g).astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        v, u = np.nonzero(inner)
        assert len(u) > 50
        d = np.c_[(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones(len(u))]
        c = gt.markers_L[k]
        a, b, cc = (d * d).sum(1), -2 * d @ c, c @ c - r * r
        t = (-b - np.sqrt(b * b - 4 * a * cc)) / (2 * a)
        # 0.05 mm rounding to the 0.1 mm unit + the render's 40 x 20 sphere facets
        assert np.abs(z[v, u] - t).max() <= unit / 2 + 0.12e-3


@pytest.mark.parametrize("size", [(848, 480), (1280, 720)])
@pytest.mark.parametrize("distance", [0.5, 1.0, 2.0])
def test_depth_noise_matches_intels_formula(size, distance):
    """On a flat target the RMS error is Z^2 subpixel / (f B) within 10 %."""
    spec = load_camera_spec()
    intr = spec.mode("depth", size).intrinsics
    z = np.full((intr.height, intr.width), distance, np.float32)
    # 848x480: the default 1 mm unit; 1280x720 is finer than 1 mm at 0.5 m, so use 0.1 mm.
    unit = 0.001 if size == (848, 480) else 0.0001
    out = depth_model(
        z, intr, spec.baseline, unit, spec.disparity_search, DepthNoise(), np.random.default_rng(5)
    )
    valid = out > 0
    measured = np.sqrt(np.mean((out[valid] * unit - distance) ** 2))
    expected = float(intel_depth_rms(distance, intr.fx, spec.baseline, spec.subpixel))
    assert measured == pytest.approx(expected, rel=0.10)
    # The figures of docs/camera.md at 848x480: 0.94 mm at 0.5 m, 3.8 mm at 1 m, 15 mm at 2 m.
    if size == (848, 480):
        assert expected * 1000 == pytest.approx(
            {0.5: 0.94, 1.0: 3.8, 2.0: 15.0}[distance], rel=0.02
        )


def test_left_band_and_min_z():
    spec = load_camera_spec()
    intr = spec.mode("depth").intrinsics
    rng = np.random.default_rng(0)
    z = np.full((intr.height, intr.width), 0.8, np.float32)
    out = depth_model(
        z, intr, spec.baseline, 0.001, spec.disparity_search, DepthNoise(noise=False), rng
    )
    band = intr.fx * spec.baseline / 0.8  # 26.5 px
    assert np.all(out[:, : int(band)] == 0)
    assert np.all(out[:, int(np.ceil(band)) :] == 800)
    near = np.full_like(z, 0.12)  # MinZ at 848x480 = 424.8 * 0.05 / 126 = 0.169 m
    assert not depth_model(
        near, intr, spec.baseline, 0.001, spec.disparity_search, DepthNoise(), rng
    ).any()


def test_occlusion_band_left_of_a_near_object():
    """A near box in front of a far wall: the right imager cannot see the strip left of it."""
    spec = load_camera_spec()
    intr = spec.mode("depth").intrinsics
    z = np.full((intr.height, intr.width), 1.5, np.float32)
    z[200:300, 400:500] = 0.5
    model = DepthNoise(noise=False, edges=False, left_band=False)
    out = depth_model(
        z, intr, spec.baseline, 0.001, spec.disparity_search, model, np.random.default_rng(0)
    )
    width = intr.fx * spec.baseline * (1 / 0.5 - 1 / 1.5)  # 28.3 px
    assert np.all(out[250, 400 - int(width) : 400] == 0)
    assert out[250, 400 - int(width) - 2] == 1500
    assert np.all(out[250, 400:500] == 500) and out[250, 501] == 1500


def test_edges_fatten_silhouettes_and_drop_pixels():
    spec = load_camera_spec()
    intr = spec.mode("depth").intrinsics
    z = np.full((intr.height, intr.width), 1.5, np.float32)
    z[200:300, 400:500] = 0.5
    model = DepthNoise(noise=False, occlusion=False, left_band=False, edge_width=2, edge_holes=0.3)
    out = depth_model(
        z, intr, spec.baseline, 0.001, spec.disparity_search, model, np.random.default_rng(0)
    )
    ring = out[198:200, 400:500]  # 2 px above the box: now foreground or lost
    assert set(np.unique(ring)) <= {0, 500}
    lost = (ring == 0).mean()
    assert 0.15 < lost < 0.45
    assert np.all(out[150, :] == 1500)


def test_depth_matched_from_the_ir_pair_is_the_plates_depth_where_the_dots_fall():
    """``source = "matcher"``: SGBM on the rendered IR pair, brought to the depth
    mode's pixels.  On the passive tool's front plate (0.6 m, eroded clear of its
    edges) it finds depth on most of the plate, its disparity within a fifth of a
    px of the rendered depth's (median; half a px at the 95th percentile, to the
    matcher's 1/16 px step: the errors fall on levels 1/8 px apart, and by the noise's
    draw the 95th percentile is 0.37 or 0.50 px, 0.5005 on 2 of 8 draws before and
    after the streams drew their noise apart).  A wrong f * B (the IR mode's focal in
    place of the depth mode's) would put it 17 px off, a wrong map to the depth mode
    would put the plate's pixels on the wall."""
    rig = SimRig(get_tool("passive"))
    rig.set_configuration([0.1, 0.0, 0.0])
    z_true, labels, _ = depth_and_labels(rig, SensorModel.exact())
    plate = inner_plate(rig, labels)
    assert plate.sum() > 2000
    sensor = SensorModel(depth=DepthNoise(source="matcher"))
    cam = SimCamera(rig, streams=("depth",), emitter=True, sensor=sensor)
    with cam:
        z = cam.read().images["depth"].astype(float) * cam.depth_scale
    found = plate & (z > 0)
    fb = rig.intrinsics["depth"].fx * load_camera_spec().baseline
    disparity_error = fb / z[found] - fb / z_true[found]  # px
    assert found.sum() > 0.6 * plate.sum()
    assert abs(np.median(disparity_error)) < 0.2  # SGBM's subpixel bias: about 1/8 px
    assert np.percentile(np.abs(disparity_error), 95) < 0.5 + 1 / 16


def test_matched_depth_carries_the_d4s_noise_or_the_matchers_own():
    """``matcher_noise = "d4"``: the still pair is matched once and the D4's disparity
    noise drawn on it each frame, so a plate pixel's disparity varies from frame to
    frame by Intel's 0.08 px with Z16's 1 mm unit on top (0.12 px of disparity at
    0.41 m, a uniform error of step / sqrt(12)); ``"imagers"``: SGBM on the pair with
    the imagers' noise varies more (0.11 px on this plate), its subpixel being
    coarser than the D4's."""
    rig = SimRig(get_tool("passive"))
    rig.set_configuration([0.1, 0.0, 0.0])
    _, labels, _ = depth_and_labels(rig, SensorModel.exact())
    plate = inner_plate(rig, labels)
    fb = rig.intrinsics["depth"].fx * load_camera_spec().baseline
    spread = {}
    for noise in ("d4", "imagers"):
        sensor = SensorModel(depth=DepthNoise(source="matcher", matcher_noise=noise))
        cam = SimCamera(rig, streams=("depth",), emitter=True, sensor=sensor)
        with cam:
            z = np.stack([cam.read().images["depth"] for _ in range(12)]).astype(float)
        z *= cam.depth_scale
        always = plate & np.all(z > 0, axis=0)
        d = fb / z[:, always]
        spread[noise] = float(np.median(d.std(axis=0, ddof=1)))
    z_plate = fb / np.median(d)
    unit = fb / z_plate - fb / (z_plate + 1e-3)  # 1 mm of depth in disparity, px
    expected = np.hypot(0.08, unit / np.sqrt(12))
    assert spread["d4"] == pytest.approx(expected, rel=0.15), (spread, expected)
    assert spread["imagers"] > 1.2 * spread["d4"], spread


def test_geometric_subpixel_takes_the_windows_mean_where_sgbm_matched_within_a_pixel():
    """Where SGBM's whole pixel is within one of the truth, the texture-weighted mean
    of the true disparity of its surface under the window (one textured column at
    10.3 px beside one at 11.0 px with four times its texture: 10.86 px; a nearer
    object's edge at 30 px in the window, with more texture still, does not count);
    a window without texture takes its pixel's own; a mismatch (3 px off) and a hole
    stay as SGBM made them."""
    from twin.sim.stereo_matcher import geometric_subpixel

    true = np.full((40, 40), 10.3, np.float32)
    true[:, 20:] = 11.0
    true[:, 24:] = 30.0  # a nearer object from column 24 on
    left = np.zeros((40, 40), np.uint8)
    left[:, 18] = 2  # a 2-DN ridge: gradients of 1 DN either side
    left[:, 21] = 4  # a 4-DN ridge: gradients of 2 DN, four times the energy
    left[:, 25] = 8  # the object's ridge: 4 DN at column 24, in the window of (20, 20)
    sgbm = np.full((40, 40), 10.0, np.float32)
    sgbm[:, 20:] = 11.0
    sgbm[:, 24:] = 30.0
    sgbm[5, 5] = 0.0  # a hole
    sgbm[30, 35] = 14.0  # a mismatch
    out = geometric_subpixel(sgbm, true, left, 9)
    # the window around (20, 20) sees both ridges: (2 * 10.3 + 8 * 11.0) / 10
    assert out[20, 20] == pytest.approx((2 * 10.3 + 8 * 11.0) / 10, abs=1e-4)
    assert out[20, 2] == pytest.approx(10.3)  # no texture within 4 px: its own
    assert out[5, 5] == 0.0 and out[30, 35] == 14.0


def test_the_matched_depth_refined_to_the_geometry_has_no_whole_pixel_lock():
    """On the passive tool's plate at 0.41 m SGBM's disparity is a sixth of a pixel
    off its geometry's (median; 1.2 mm of depth), locked to whole pixels; with
    ``matcher_subpixel = "geometry"`` and the D4's noise switched down, the plate's
    disparity is the geometry's to a hundredth of a pixel."""
    rig = SimRig(get_tool("passive"))
    rig.set_configuration([0.1, 0.0, 0.0])
    z_true, labels, _ = depth_and_labels(rig, SensorModel.exact())
    plate = inner_plate(rig, labels)
    fb = rig.intrinsics["depth"].fx * load_camera_spec().baseline
    error = {}
    for subpixel, z in matched_without_noise(rig).items():
        found = plate & (z > 0)
        assert found.sum() > 0.9 * plate.sum()
        error[subpixel] = np.median(fb / z[found] - fb / z_true[found])
    assert abs(error["sgbm"]) > 0.1, error
    assert abs(error["geometry"]) < 0.01, error


def test_at_a_spheres_centre_pixel_the_refined_match_reads_its_front_surface():
    """At each sphere's centre pixel (0.39-0.40 m) SGBM's window smears the curved
    face and reads 2-4.5 mm behind the front surface (mean near 3 mm); the refined
    match reads within 1.5 mm of it (docs/real-cameras.md: why v5 moves method 2)."""
    rig = SimRig(get_tool("passive"))
    rig.set_configuration([0.1, 0.0, 0.0])
    z_true, _, _ = depth_and_labels(rig, SensorModel.exact())
    intr, gt = rig.intrinsics["depth"], rig.ground_truth("depth")
    uv = np.rint(gt.markers_L[:, :2] / gt.markers_L[:, 2:] * [intr.fx, intr.fy]
                 + [intr.cx, intr.cy]).astype(int)  # fmt: skip
    front = z_true[uv[:, 1], uv[:, 0]]
    assert np.all(np.abs(gt.markers_L[:, 2] - front - rig.marker_radius()) < 0.5e-3)
    behind = {k: z[uv[:, 1], uv[:, 0]] - front for k, z in matched_without_noise(rig).items()}
    assert np.all(behind["geometry"] > 0) and behind["geometry"].max() < 1.6e-3, behind
    assert behind["sgbm"].mean() > 2.5e-3 and behind["sgbm"].min() > 1.5e-3, behind


def test_a_still_scenes_depth_geometry_is_kept_and_only_the_draws_differ():
    """depth_model from a held depth_geometry is depth_model from the depth itself, bit for
    bit, frame after frame (same generator), with every effect on: a still scene's
    fattened silhouettes, bands and minimum range are worked out once."""
    from twin.sim.sensor import depth_geometry

    spec = load_camera_spec()
    intr = spec.mode("depth").intrinsics
    z = np.full((intr.height, intr.width), 1.5, np.float32)
    z[200:300, 400:500] = 0.5
    z[:, :3] = 0.0
    model = DepthNoise(edge_width=2, edge_holes=0.3)
    args = (intr, spec.baseline, 0.001, spec.disparity_search, model)
    held = depth_geometry(z, intr, spec.baseline, spec.disparity_search, model)
    a, b = np.random.default_rng(5), np.random.default_rng(5)
    frames = [(depth_model(z, *args, a), depth_model(held, *args, b)) for _ in range(3)]
    for direct, kept in frames:
        np.testing.assert_array_equal(direct, kept)
    assert not np.array_equal(frames[0][1], frames[1][1])  # the noise and holes are new
    assert held.valid[250, 400 - 27 : 400].sum() == 0  # the occluded strip stays out
