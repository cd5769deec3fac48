"""The rig's surroundings in the twin, a bench scenario's ``[scene]`` table:
the camera mount moved back from the arm (the work envelope beyond the arm's
reach), the lab's visible and near-infrared light, markers covered by an
opaque cap (a finger, a drape).  The twin applies them (``twin/sim/rig.py``,
``twin/sim/camera.py``); the real rig ignores the table.  SI units.
"""

from __future__ import annotations

from dataclasses import dataclass

from twin.config import ConfigError

#: Bounds of the table's values: the support's rail, and lighting from dark to bright.
MAX_CAMERA_DISTANCE = 2.0
MAX_LIGHT = 10.0


@dataclass(frozen=True)
class Scene:
    """- ``camera_distance``: metres the camera support moves back along the camera's
      view (the GT's camera triplet moves with it; negative: nearer);
    - ``visible_light``: the lab's visible lighting, times the model's (the colour
      stream; 0 = dark);
    - ``ir_light``: the lab's near-infrared ambient light, times its default (the IR
      streams; an incandescent lamp or sunlight raises it, LED lighting does not);
    - ``covered_markers``: indices of the tool's markers under an opaque cap (the
      image target has none to cover);
    - ``covered_share``: a share of the markers capped as well, the first
      ``round(share * N)`` of them (a factor a study can vary)."""

    camera_distance: float = 0.0
    visible_light: float = 1.0
    ir_light: float = 1.0
    covered_markers: tuple[int, ...] = ()
    covered_share: float = 0.0

    def __post_init__(self) -> None:
        if not 0 <= self.covered_share <= 1:
            raise ConfigError(f"scene.covered_share = {self.covered_share}: expected in [0, 1]")
        if not -0.1 <= self.camera_distance <= MAX_CAMERA_DISTANCE:
            raise ConfigError(
                f"scene.camera_distance = {self.camera_distance}: expected in "
                f"[-0.1, {MAX_CAMERA_DISTANCE}] m"
            )
        for key in ("visible_light", "ir_light"):
            v = getattr(self, key)
            if not 0 <= v <= MAX_LIGHT:
                raise ConfigError(f"scene.{key} = {v}: expected in [0, {MAX_LIGHT:g}]")
        bad = [i for i in self.covered_markers if not 0 <= i < 8]
        if bad or len(set(self.covered_markers)) != len(self.covered_markers):
            raise ConfigError(
                f"scene.covered_markers = {list(self.covered_markers)}: expected distinct "
                "marker indices from 0"
            )

    @property
    def default(self) -> bool:
        return self == Scene()

    def covered(self, n_markers: int) -> tuple[int, ...]:
        """The capped markers of a tool with ``n_markers``."""
        share = range(int(round(self.covered_share * n_markers)))
        return tuple(sorted(set(self.covered_markers) | set(share)))
