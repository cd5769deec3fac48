"""The rig as built, applied to the twin's model: the true cameras (focal
length, principal point, lens pose) that the renderer uses while the
trackers get the reported ones, the tool's markers off their CAD, and the
active tool's LEDs glowing around their dies (``twin/realism.py`` draws the
errors).  Without a rig instance nothing here changes the model.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace

import mujoco
import numpy as np

from twin.interfaces import Intrinsics
from twin.realism import RigInstance
from twin.transforms import matrix_from_quat, quat_from_matrix, rotation_from_rpy

#: The tool's LED glows (one material each, so each can dim by its radiation pattern).
GLOW_PREFIX = "glow"
#: Geom group of the glows: drawn on the IR streams only (twin/sim/camera.py).
GLOW_GROUP = 4
#: The image target's print: a sheet this thick (m) on its plate's face.
PRINT_THICKNESS = 1e-4


def true_intrinsics(
    reported: Intrinsics, stream: str, instance: RigInstance | None, default_width: int
) -> Intrinsics:
    """The camera a stream really is, from what it reports: focal length scaled and
    principal point moved (offsets are px at the default mode, scaled with the width)."""
    if instance is None:
        return reported
    scale = instance.focal_scale[stream]
    du, dv = np.asarray(instance.principal_offset_px[stream]) * reported.width / default_width
    return replace(
        reported,
        fx=reported.fx * scale,
        fy=reported.fy * scale,
        cx=reported.cx + float(du),
        cy=reported.cy + float(dv),
    )


def true_lens_poses(
    T_depth_lens: Mapping[str, np.ndarray], instance: RigInstance | None
) -> dict[str, np.ndarray]:
    """Each lens's true pose in the CAD depth frame (``T_depth_lens @ T_cad_true``)."""
    out = {}
    for s, T in T_depth_lens.items():
        if instance is None:
            out[s] = T
        elif s == "projector":
            out[s] = instance.T_module @ T
        else:
            out[s] = T @ instance.T_cad_true(T, s)
    return out


def build_tool_as_built(
    spec: mujoco.MjSpec, prefix: str, instance: RigInstance | None, marker_radius: float
) -> None:
    """Move the tool's markers by their print error; give an active tool's LEDs
    their glows at their dies (the LED shells stay where they are); glue the
    image target's print onto its plate where the instance placed it."""
    if instance is None:
        return
    _glue_print(spec, prefix, instance)
    markers = []
    for i in range(len(instance.marker_offsets)):
        geom = spec.geom(f"{prefix}marker{i}")
        if geom is None:
            break
        geom.pos = np.asarray(geom.pos) + instance.marker_offsets[i]
        markers.append(geom)
    leds = instance.realism.leds
    if not leds.enabled or not markers or markers[0].material != f"{prefix}led_diffuser":
        return
    body = spec.body(f"{prefix}frame")
    for i, geom in enumerate(markers):
        spec.add_material(name=f"{prefix}{GLOW_PREFIX}{i}", rgba=[1, 1, 1, 1], emission=1.0)
        body.add_geom(
            name=f"{prefix}{GLOW_PREFIX}{i}",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[marker_radius, 0, 0],
            pos=np.asarray(geom.pos) + instance.die_offsets[i],
            material=f"{prefix}{GLOW_PREFIX}{i}",
            group=GLOW_GROUP,
            contype=0,
            conaffinity=0,
        )


def _glue_print(spec: mujoco.MjSpec, prefix: str, instance: RigInstance) -> None:
    """The image target as printed and glued: the plate left bare and the print a
    sheet ``PRINT_THICKNESS`` thick on its face, moved in the face's plane by
    ``target_offset``, turned about its normal by ``target_rotation`` and scaled
    by ``target_scale`` (the texture stretches with the sheet).  Massless, so
    the arm moves as before."""
    plate = spec.geom(f"{prefix}plate")
    printed = f"{prefix}image_target"
    if plate is None or plate.material != printed or not instance.realism.tool.target_printed:
        return
    half = np.asarray(plate.size, float)
    R = matrix_from_quat(np.asarray(plate.quat, float))
    dx, dy = instance.target_offset
    face = np.array([dx, dy, half[2] + PRINT_THICKNESS / 2])
    plate.material = f"{prefix}tool_printed"
    spec.body(f"{prefix}frame").add_geom(
        name=f"{prefix}print",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[*(half[:2] * instance.target_scale), PRINT_THICKNESS / 2],
        pos=np.asarray(plate.pos, float) + R @ face,
        quat=quat_from_matrix(R @ rotation_from_rpy(0.0, 0.0, instance.target_rotation)),
        material=printed,
        group=plate.group,
        contype=0,
        conaffinity=0,
        density=0.0,
    )
