"""Selection task files (TOML, ``kind = "task"``): what a lab asks the
pre-selection tool (``twin select``).  A task says the working volume (a grid
over the arm's envelope, or a box of tooltip positions in the camera's lens
frame), the protocol (frames per pose, the dynamic loop), the requirements
(TRE and TOE at a percentile of the frames, jitter, detection over the volume,
latency), the candidates (cameras x tools x trackers: every compatible
combination of the lists) and the profile (``exact``, ``ideal`` or
``realistic`` with ``rigs`` instances).  SI units: m, rad, s.  Documented in
``docs/select.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from twin.config import ConfigError, check_distinct, load_file, read_toml
from twin.limits import MAX_UNITS
from twin.scenario import find_scenario

#: A profile's base scenario: the family whose recommended id it runs.
PROFILES = {"exact": "exact", "ideal": "quick", "realistic": "paper-rig"}
VOLUMES = ("envelope", "box")
#: At most this many static poses in a volume's grid.
MAX_POSES = 200


@dataclass(frozen=True)
class Volume:
    """The working volume: ``envelope`` (``grid`` levels of slide, yaw and pitch
    over the arm's limits, ``margin`` of each range left out at both ends) or
    ``box`` (``grid`` x, y, z levels from ``lo`` to ``hi``: tooltip positions in
    the lens frame of the candidate camera's first stream, m)."""

    kind: str = "envelope"
    grid: tuple[int, int, int] = (3, 3, 2)
    margin: float = 0.1
    lo: tuple[float, float, float] | None = None
    hi: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        if self.kind not in VOLUMES:
            raise ConfigError(f"volume.kind = {self.kind!r}: expected one of {list(VOLUMES)}")
        if any(n < 1 for n in self.grid) or self.poses > MAX_POSES:
            raise ConfigError(f"volume.grid = {list(self.grid)}: expected levels >= 1 and at "
                              f"most {MAX_POSES} poses in all")  # fmt: skip
        if not 0 <= self.margin < 0.5:
            raise ConfigError(f"volume.margin = {self.margin}: expected in [0, 0.5)")
        if self.kind == "box":
            if self.lo is None or self.hi is None:
                raise ConfigError("volume: a box needs lo and hi (m, in the lens frame)")
            if any(a > b for a, b in zip(self.lo, self.hi, strict=True)):
                raise ConfigError(f"volume.lo = {list(self.lo)}: expected <= hi "
                                  f"{list(self.hi)} on every axis")  # fmt: skip
            if not self.lo[2] > 0:
                raise ConfigError(f"volume.lo = {list(self.lo)}: expected z > 0 m (in front of "
                                  "the lens)")  # fmt: skip

    @property
    def poses(self) -> int:
        return self.grid[0] * self.grid[1] * self.grid[2]


@dataclass(frozen=True)
class Requirements:
    """What the task needs of a tracking system: TRE and TOE (m, rad) at
    ``percentile`` of the static frames, TJM (m, the static jitter), the share of
    static frames detected over the volume, and the latency (s: the tracker's
    median time per frame plus its lag behind the truth on the dynamic loop).
    A requirement left out is not asked."""

    tre: float | None = None
    toe: float | None = None
    tjm: float | None = None
    detection: float | None = None
    latency: float | None = None
    percentile: float = 95.0

    def __post_init__(self) -> None:
        for key, hi in (("tre", 1.0), ("toe", 3.2), ("tjm", 1.0), ("latency", 10.0)):
            v = getattr(self, key)
            if v is not None and not 0 < v <= hi:
                raise ConfigError(f"requirements.{key} = {v}: expected in (0, {hi:g}]")
        if self.detection is not None and not 0 <= self.detection <= 1:
            raise ConfigError(f"requirements.detection = {self.detection}: expected in [0, 1]")
        if not 50 <= self.percentile <= 100:
            raise ConfigError(f"requirements.percentile = {self.percentile}: expected in "
                              "[50, 100]")  # fmt: skip
        if all(getattr(self, k) is None for k in REQUIREMENTS):
            raise ConfigError(f"requirements: give at least one of {', '.join(REQUIREMENTS)}")


#: The requirements, in the order the report gives them.
REQUIREMENTS = ("tre", "toe", "tjm", "detection", "latency")


@dataclass(frozen=True)
class Candidates:
    """Every compatible (camera, tool, tracker) of the three lists; ``settings``
    of a tracker by its name (its defaults otherwise)."""

    cameras: tuple[str, ...]
    tools: tuple[str, ...]
    trackers: tuple[str, ...]
    settings: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        for key in ("cameras", "tools", "trackers"):
            names = list(getattr(self, key))
            if not names:
                raise ConfigError(f"candidates.{key}: expected at least one name")
            check_distinct(names, f"candidates.{key}")
        extra = sorted(set(self.settings) - set(self.trackers))
        if extra:
            raise ConfigError(f"candidates.settings: {extra} are not among the trackers "
                              f"{list(self.trackers)}")  # fmt: skip


@dataclass(frozen=True)
class Protocol:
    """Frames per static pose, and the dynamic loop's duration (s; 0: no dynamic
    phase, and no latency to measure)."""

    frames: int = 5
    duration: float = 4.0

    def __post_init__(self) -> None:
        if not 1 <= self.frames <= 300:
            raise ConfigError(f"protocol.frames = {self.frames}: expected in [1, 300]")
        if not 0 <= self.duration <= 60:
            raise ConfigError(f"protocol.duration = {self.duration}: expected in [0, 60] s")


@dataclass(frozen=True)
class Task:
    """One selection task."""

    id: str
    candidates: Candidates
    requirements: Requirements
    volume: Volume = Volume()
    protocol: Protocol = Protocol()
    profile: str = "ideal"
    rigs: int = 1
    seed: int = 0
    description: str = ""

    def __post_init__(self) -> None:
        if self.profile not in PROFILES:
            raise ConfigError(f"profile = {self.profile!r}: expected one of {list(PROFILES)}")
        if not 1 <= self.rigs <= 50:
            raise ConfigError(f"rigs = {self.rigs}: expected in [1, 50]")
        if self.rigs > 1 and self.profile != "realistic":
            raise ConfigError(f"rigs = {self.rigs}: rig instances are the realistic profile's "
                              f"(profile = {self.profile!r} has one rig, the twin's)")  # fmt: skip
        if not 0 <= self.seed < 2**63:
            raise ConfigError(f"seed = {self.seed}: expected an integer >= 0")
        if self.requirements.latency is not None and not self.protocol.duration:
            raise ConfigError("requirements.latency: the lag is measured on the dynamic loop; "
                              "give protocol.duration > 0 s")  # fmt: skip
        combos = len(self.candidates.cameras) * len(self.candidates.tools)
        if combos * len(self.candidates.trackers) * self.rigs > MAX_UNITS:
            raise ConfigError(f"candidates x rigs: more than {MAX_UNITS} units in one task")

    @property
    def base(self) -> str:
        """The bench scenario the units derive from (the profile's family)."""
        return PROFILES[self.profile]


def read_task(name_or_path: str) -> Task:
    """A task file (a path or a shipped ``select-*`` id); ConfigError names file and key."""
    path = find_scenario(name_or_path)
    table = read_toml(path)
    if table.pop("kind", None) != "task":
        raise ConfigError(f'{path}: not a selection task (expected kind = "task")')
    return load_file(Task, path, table)
