"""The D435i's IR dot projector, which MuJoCo cannot render as light.

The pattern is a fixed set of ray directions (seeded by the device, not by the
run).  Each frame the rays are cast into the scene with ``mj_multiRay``; a hit
is drawn into an IR image where that imager sees it (a second ray from the
lens must reach the same point), as a bilinear splat whose brightness falls
with the square of the distance.  Distances in metres.
"""

from __future__ import annotations

import mujoco
import numpy as np

from twin.interfaces import Intrinsics
from twin.transforms import apply, invert

#: Dot brightness (DN) on a surface 0.5 m from the projector.
DOT_DN_AT_HALF_METRE = 170.0


class DotProjector:
    """Casts the fixed dot pattern and draws it into the IR images."""

    def __init__(
        self,
        model: mujoco.MjModel,
        site: int,
        exclude_body: int,
        dots: int,
        fov_deg: tuple[float, float],
        seed: int,
    ) -> None:
        self.model, self.site, self.exclude_body = model, site, exclude_body
        #: Dot directions in the projector frame (optical convention, z forward).
        self.directions = pattern_directions(dots, fov_deg, seed)
        self._geomid = np.zeros(dots, np.int32)
        self._dist = np.zeros(dots)

    def _cast(self, data: mujoco.MjData, origin: np.ndarray, vectors: np.ndarray) -> np.ndarray:
        n = len(vectors)
        geomid, dist = self._geomid[:n], self._dist[:n]
        mujoco.mj_multiRay(
            self.model, data, origin, vectors.reshape(-1), None, 1, self.exclude_body,
            geomid, dist, None, n, 50.0,
        )  # fmt: skip
        return np.where(geomid >= 0, dist, np.inf)

    def hits(self, data: mujoco.MjData) -> np.ndarray:
        """(K, 3) points in MuJoCo's world where dots land."""
        origin = data.site_xpos[self.site].copy()
        vectors = self.directions @ data.site_xmat[self.site].reshape(3, 3).T
        dist = self._cast(data, origin, vectors)
        ok = np.isfinite(dist)
        return origin + vectors[ok] * dist[ok, None]

    def draw(
        self,
        image: np.ndarray,
        data: mujoco.MjData,
        hits_M: np.ndarray,
        T_M_L: np.ndarray,
        intr: Intrinsics,
    ) -> np.ndarray:
        """Add the dots that the lens ``T_M_L`` sees to a uint8 IR image."""
        if len(hits_M) == 0:
            return image
        lens = T_M_L[:3, 3]
        to_hit = hits_M - lens
        reach = np.linalg.norm(to_hit, axis=1)
        seen = self._cast(data, lens.copy(), to_hit / reach[:, None]) >= reach - 1e-4
        p_L = apply(invert(T_M_L), hits_M[seen])
        front = p_L[:, 2] > 0
        uv = intr.project(p_L[front])
        r_proj = np.linalg.norm(hits_M[seen][front] - data.site_xpos[self.site], axis=1)
        return splat(image, uv, dot_brightness(r_proj))


def pattern_directions(dots: int, fov_deg: tuple[float, float], seed: int) -> np.ndarray:
    """(dots, 3) unit ray directions of the device's pattern, projector frame (z forward)."""
    rng = np.random.default_rng(seed)
    tan_h, tan_v = np.tan(np.radians(np.asarray(fov_deg) / 2))
    d = np.c_[rng.uniform(-tan_h, tan_h, dots), rng.uniform(-tan_v, tan_v, dots), np.ones(dots)]
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def dot_brightness(range_m: np.ndarray) -> np.ndarray:
    """A dot's brightness (DN) on a surface ``range_m`` from the projector: 1/r^2."""
    return DOT_DN_AT_HALF_METRE * (0.5 / np.asarray(range_m, float)) ** 2


def splat(image: np.ndarray, uv: np.ndarray, dn: np.ndarray) -> np.ndarray:
    """Add dots of ``dn`` DN at sub-pixel ``uv`` (K, 2) to a uint8 image, bilinearly."""
    h, w = image.shape
    u0, v0 = np.floor(uv[:, 0]).astype(int), np.floor(uv[:, 1]).astype(int)
    fu, fv = uv[:, 0] - u0, uv[:, 1] - v0
    acc = image.astype(np.float32)
    for du, dv, wgt in (
        (0, 0, (1 - fu) * (1 - fv)),
        (1, 0, fu * (1 - fv)),
        (0, 1, (1 - fu) * fv),
        (1, 1, fu * fv),
    ):
        uu, vv = u0 + du, v0 + dv
        inside = (uu >= 0) & (uu < w) & (vv >= 0) & (vv < h)
        np.add.at(acc, (vv[inside], uu[inside]), (dn * wgt)[inside])
    return np.clip(acc, 0, 255).astype(np.uint8)
