"""The reference-frame convention of a triplet of spheres (paper, Fig. 4).

Each of the frames W (world), T (tool) and C (camera support) is defined by
the centres a, b, c of three spheres: origin at a, x towards b, z normal to
the plane of the triplet (x cross (c - a)), y = z cross x, so c lies in the
xy-plane with y > 0.  The models place their triplets so, and the scan-based
ground truth builds its frames with the same function.  numpy only.
"""

from __future__ import annotations

import numpy as np

from twin.transforms import make_T


def frame_from_triplet(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Pose ``T_X_F`` of the triplet frame F in the frame X of the points (metres)."""
    a, b, c = (np.asarray(p, float).reshape(3) for p in (a, b, c))
    x = b - a
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("triplet spheres a and b coincide: cannot define the x axis")
    x /= np.linalg.norm(x)
    z = np.cross(x, c - a)
    if np.linalg.norm(z) < 1e-9:
        raise ValueError("triplet spheres are collinear: cannot define the z axis")
    z /= np.linalg.norm(z)
    y = np.cross(z, x)
    return make_T(np.column_stack([x, y, z]), a)
