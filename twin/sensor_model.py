"""The sensor model's settings: image noise and the D435i depth error, as a
scenario's ``[sensor]`` table gives them.  The models themselves run in the
twin (``twin/sim/sensor.py``); this file is their configuration only (numpy,
no renderer), so scenarios load without MuJoCo or OpenCV.

Depth in metres along the optical axis (z), images in 8-bit digital numbers (DN).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from twin.config import check_bounds


@dataclass(frozen=True)
class ImageNoise:
    """Exposure, gain and noise of the colour and IR imagers.

    ``exposure`` and ``gain`` scale the rendered signal (1 = as rendered);
    noise is Gaussian with variance ``read_noise**2 + shot_noise * signal``
    (DN^2).  ``enabled = False`` leaves the rendered image untouched.
    """

    enabled: bool = True
    exposure: float = 1.0
    gain: float = 1.0
    read_noise: float = 1.5
    shot_noise: float = 0.15

    def __post_init__(self) -> None:
        check_bounds(self, ("read_noise", "shot_noise"), ("exposure", "gain"))


#: Where the twin's depth comes from (``DepthNoise.source``).
DEPTH_SOURCES = ("model", "matcher")
#: Whose frame-to-frame noise a matched depth carries (``DepthNoise.matcher_noise``).
MATCHER_NOISES = ("imagers", "d4")
#: Where a matched disparity's fraction of a pixel comes from (``matcher_noise = "d4"``).
MATCHER_SUBPIXELS = ("sgbm", "geometry")


@dataclass(frozen=True)
class DepthNoise:
    """The D435i depth error (docs/camera.md, "Depth error"), each effect switchable.

    - ``noise``: Gaussian error with Intel's RMS ``Z^2 * subpixel / (f * B)``;
    - ``quantisation``: Z16 in the device's 1 mm unit; off, the camera
      switches to a 0.1 mm unit (a D435i ``depth_units`` setting);
    - ``min_z``: no depth closer than ``f * B / disparity_search``;
    - ``left_band``: no depth in the left band of width ``f * B / Z`` px that
      only the left imager sees;
    - ``occlusion``: no depth where the right imager is blocked by a nearer
      object (the band left of each near silhouette);
    - ``edges``: silhouettes fattened by ``edge_width`` px (the matcher's
      window) and a fraction ``edge_holes`` of edge pixels lost;
    - ``source``: where the twin's depth comes from: ``"model"``, the rendered
      depth through the effects above (and a realistic unit's ``[realism.depth]``),
      or ``"matcher"``, a stereo matcher (OpenCV's SGBM with a
      ``matcher_window`` px block) on the rendered IR pair under the projector's
      dots, brought to the depth mode's pixels as the D4 does; the matcher makes
      its own holes and edges, so the effects above do not apply to it;
    - ``matcher_noise``: the matcher's frame-to-frame noise: ``"imagers"``, SGBM's
      on the pair with its imagers' noise (SGBM's subpixel is coarser than the
      D4's 0.08 px: 0.11 px on a plate at 0.4 m, more on small curved markers),
      or ``"d4"``, SGBM on the noise-free pair (its response to the scene: where
      the window puts small objects, its holes) with the D4's measured noise on
      the disparity (``subpixel``, and a realistic unit's correlation,
      non-linearity and 1/32 px step);
    - ``matcher_subpixel`` (with ``matcher_noise = "d4"``): the matched disparity's
      fraction of a pixel: ``"sgbm"``, SGBM's own, which on the projector's sparse
      dots locks to whole pixels (up to 0.4 px: 2-4 % of the depth at 2-3 m, a few
      mm at 0.4 m), or ``"geometry"``, the D4's refined match: where SGBM matched
      within a pixel, the texture-weighted mean of the true disparity under its
      window (``twin.sim.stereo_matcher.geometric_subpixel``), so the subpixel
      error is the D4 noise model's alone.
    """

    noise: bool = True
    quantisation: bool = True
    min_z: bool = True
    left_band: bool = True
    occlusion: bool = True
    edges: bool = True
    subpixel: float = 0.08
    edge_width: int = 2
    edge_holes: float = 0.3
    edge_jump: float = 0.02
    source: str = "model"
    matcher_window: int = 9
    matcher_noise: str = "imagers"
    matcher_subpixel: str = "sgbm"

    def __post_init__(self) -> None:
        check_bounds(self, ("edge_width", "edge_jump"), ("subpixel",))
        if self.source not in DEPTH_SOURCES:
            raise ValueError(
                f"DepthNoise.source = {self.source!r}: expected one of {list(DEPTH_SOURCES)}"
            )
        if self.matcher_noise not in MATCHER_NOISES:
            raise ValueError(
                f"DepthNoise.matcher_noise = {self.matcher_noise!r}: expected one of "
                f"{list(MATCHER_NOISES)}"
            )
        if self.matcher_subpixel not in MATCHER_SUBPIXELS:
            raise ValueError(
                f"DepthNoise.matcher_subpixel = {self.matcher_subpixel!r}: expected one of "
                f"{list(MATCHER_SUBPIXELS)}"
            )
        if self.matcher_subpixel == "geometry" and self.matcher_noise != "d4":
            raise ValueError(
                'DepthNoise.matcher_subpixel = "geometry" takes the noise-free pair\'s '
                f'match: it needs matcher_noise = "d4", not {self.matcher_noise!r}'
            )
        if self.matcher_window not in range(3, 13, 2):
            raise ValueError(
                f"DepthNoise.matcher_window = {self.matcher_window!r}: expected an odd "
                "number of px from 3 to 11 (SGBM's block)"
            )
        if not 0 <= self.edge_holes <= 1:
            raise ValueError(f"DepthNoise.edge_holes = {self.edge_holes!r}: must be in [0, 1]")

    @classmethod
    def off(cls) -> DepthNoise:
        """Exact depth: only the Z16 encoding (rounding to a 0.1 mm unit) remains."""
        flags = {f.name: False for f in fields(cls) if f.type in ("bool", bool)}
        return cls(**flags)


@dataclass(frozen=True)
class SensorModel:
    """All sensor effects of a run; ``SensorModel.exact()`` switches them all off."""

    image: ImageNoise = ImageNoise()
    depth: DepthNoise = DepthNoise()

    @classmethod
    def exact(cls) -> SensorModel:
        return cls(ImageNoise(enabled=False), DepthNoise.off())
