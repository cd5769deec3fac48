"""The twin's surroundings (a bench scenario's [scene], twin/scene.py): the camera
support moved back, markers capped, the lab's visible and near-infrared light."""

import numpy as np
import pytest

from twin.config import ConfigError
from twin.scene import Scene
from twin.sim.camera import SimCamera
from twin.sim.rig import SimRig
from twin.transforms import invert

Q = [0.1, 0.0, 0.0]


def _rig(scene: Scene | None = None, tool: str = "active") -> SimRig:
    rig = SimRig(tool, scene=scene)
    rig.set_configuration(Q)
    return rig


def test_moving_the_camera_back_moves_the_lens_along_its_view_and_keeps_the_gt_chain():
    near, far = _rig(), _rig(Scene(camera_distance=0.3))
    a, b = near.ground_truth("ir1"), far.ground_truth("ir1")
    # the lens went 0.3 m back along its own z: every point is 0.3 m deeper, nothing else
    assert b.tip_L - a.tip_L == pytest.approx([0.0, 0.0, 0.3], abs=1e-7)  # the CAD quat: 8 digits
    # the camera triplet C rode with the camera: lens to C is the CAD's still
    T_L_C = [invert(r.T_M_lens("ir1")) @ r.T_M_C() for r in (near, far)]
    assert np.allclose(T_L_C[0], T_L_C[1], atol=1e-9)


def _blob_count(image: np.ndarray) -> int:
    import cv2

    n, _ = cv2.connectedComponents((image > 200).astype(np.uint8))
    return n - 1


def _ir1(scene: Scene | None) -> np.ndarray:
    with SimCamera(_rig(scene), ("ir1",)) as cam:
        cam._noiser.noise = cam._noiser.noise.__class__(enabled=False)
        return cam.read().image("ir1")


def test_covered_markers_vanish_from_the_image():
    assert _blob_count(_ir1(None)) == 4
    assert _blob_count(_ir1(Scene(covered_markers=(0, 1)))) == 2
    assert _blob_count(_ir1(Scene(covered_share=0.75))) == 1
    assert Scene(covered_share=0.5, covered_markers=(3,)).covered(4) == (0, 1, 3)
    _rig(Scene(covered_markers=(1,)), tool="image-target")  # nothing to cover: no error
    with pytest.raises(ValueError, match="markers 0..3"):
        _rig(Scene(covered_markers=(5,)))


def _frames(scene: Scene) -> dict:
    with SimCamera(_rig(scene), ("color", "ir1")) as cam:
        cam._noiser.noise = cam._noiser.noise.__class__(enabled=False)
        f = cam.read()
        return {s: f.image(s).astype(float) for s in ("color", "ir1")}


def test_visible_light_reaches_the_colour_stream_only_and_ir_light_the_ir_streams_only():
    base = _frames(Scene())
    dark, lamp = _frames(Scene(visible_light=0.3)), _frames(Scene(ir_light=3.0))
    assert np.array_equal(dark["ir1"], base["ir1"])
    assert np.array_equal(lamp["color"], base["color"])
    assert dark["color"].mean() < 0.5 * base["color"].mean()
    background = base["ir1"] < 100  # the scene, not the saturated LEDs
    assert lamp["ir1"][background].mean() > 2.0 * base["ir1"][background].mean()


def test_a_bad_scene_is_a_config_error():
    with pytest.raises(ConfigError, match="scene.camera_distance = 3.0"):
        Scene(camera_distance=3.0)
    with pytest.raises(ConfigError, match="scene.visible_light = -1"):
        Scene(visible_light=-1)
    with pytest.raises(ConfigError, match="covered_markers = \\[1, 1\\]"):
        Scene(covered_markers=(1, 1))
    with pytest.raises(ConfigError, match="covered_share = 2"):
        Scene(covered_share=2)
