"""Rigid transforms as 4x4 homogeneous matrices, column vectors.

``T_a_b`` maps coordinates in frame b to frame a (the pose of b in a).
Quaternions are (w, x, y, z).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

#: MuJoCo camera frame (looks down -z, +y up) -> OpenCV optical frame
#: (x right, y down, z forward): a rotation by pi about x.
R_MUJOCO_CAMERA_OPTICAL = np.diag([1.0, -1.0, -1.0])


def make_T(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """4x4 transform from a 3x3 rotation and a translation (metres)."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.asarray(t, float).reshape(3)
    return T


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform, exact for orthonormal rotations."""
    R, t = T[:3, :3], T[:3, 3]
    return make_T(R.T, -R.T @ t)


def apply(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Map Nx3 (or 3,) points by ``T``."""
    p = np.asarray(points, float)
    return p @ T[:3, :3].T + T[:3, 3]


def mujoco_camera_to_optical(xpos: np.ndarray, xmat: np.ndarray) -> np.ndarray:
    """Pose of the OpenCV lens frame from a MuJoCo camera's world pose.

    ``xpos`` (3,) and ``xmat`` (3x3 or 9,) are MuJoCo's ``cam_xpos`` and
    ``cam_xmat``; the result is ``T_world_lens`` with the lens frame in the
    OpenCV convention.
    """
    R = np.asarray(xmat, float).reshape(3, 3) @ R_MUJOCO_CAMERA_OPTICAL
    return make_T(R, xpos)


def rotation_from_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) @ Ry(pitch) @ Rx(roll), radians (rotations about fixed x, y, z)."""
    return Rotation.from_euler("xyz", [roll, pitch, yaw]).as_matrix()


def quat_from_matrix(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) with w >= 0 of a rotation matrix, or (N, 4) of (N, 3, 3)."""
    q = Rotation.from_matrix(R).as_quat(scalar_first=True)
    return np.where(q[..., :1] >= 0, q, -q)


def matrix_from_quat(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a quaternion (w, x, y, z), or (N, 3, 3) of (N, 4); normalised first."""
    return Rotation.from_quat(q, scalar_first=True).as_matrix()
