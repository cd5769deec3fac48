"""Study files (TOML, ``kind = "study"``): a base bench scenario and the factors
to vary, with a design that turns them into study points (units).

``trackers`` picks some of the base's trackers.  A factor is a key of the bench
scenario (dotted, as in its TOML: ``static.frames``, ``realism.rig_seed``,
``sensor.image.gain``; a tracker's key by its name:
``trackers.ir-pnp.fps``, ``trackers.ir-pnp.settings.threshold``) with ``levels``,
or with a ``range = [lo, hi]`` for a Latin hypercube.  Designs: ``full`` (every
combination of levels), ``oat`` (one at a time around the base: each level of
each factor, the others at the base's values), ``lhs`` (``samples`` points of
scipy's Latin hypercube, ``seed``d).  Documented in ``docs/scenarios.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from twin.config import ConfigError, check_distinct, load_file, read_toml
from twin.errors import TwinError
from twin.limits import MAX_UNITS
from twin.lineage import lineage_table
from twin.scenario import find_scenario

DESIGNS = ("full", "oat", "lhs")


@dataclass(frozen=True)
class Factor:
    """One factor: the scenario key it sets and its levels (or an LHS range)."""

    key: str
    levels: tuple[int | float | str | bool, ...] = ()
    range: tuple[float, float] | None = None
    integer: bool = False

    def __post_init__(self) -> None:
        if not self.key or self.key.startswith(".") or ".." in self.key:
            raise ConfigError(f"factors.key = {self.key!r}: expected a dotted scenario key")
        if not self.levels and self.range is None:
            raise ConfigError(f"factors.{self.key}: give levels or a range")
        if self.range is not None and not self.range[0] < self.range[1]:
            raise ConfigError(f"factors.{self.key}.range = {list(self.range)}: expected lo < hi")


@dataclass(frozen=True)
class Selection:
    """The pre-selection's constraints (``[selection]``): a tracker is selected when
    every unit of the study meets them (SI: m, a share of frames)."""

    tre_max: float = 0.002
    detection_min: float = 0.99

    def __post_init__(self) -> None:
        if not 0 < self.tre_max <= 1:
            raise ConfigError(f"selection.tre_max = {self.tre_max}: expected in (0, 1] m")
        if not 0 <= self.detection_min <= 1:
            raise ConfigError(f"selection.detection_min = {self.detection_min}: expected in [0, 1]")


@dataclass(frozen=True)
class Study:
    """One study file."""

    id: str
    base: str
    factors: tuple[Factor, ...]
    design: str = "full"
    samples: int = 0
    seed: int = 0
    description: str = ""
    trackers: tuple[str, ...] = ()
    selection: Selection = Selection()

    def __post_init__(self) -> None:
        if self.design not in DESIGNS:
            raise ConfigError(f"design = {self.design!r}: expected one of {', '.join(DESIGNS)}")
        if not self.factors:
            raise ConfigError("factors: expected at least one [[factors]] table")
        check_distinct([f.key for f in self.factors], "factors")
        if self.design == "lhs":
            if not 1 <= self.samples <= MAX_UNITS:
                raise ConfigError(
                    f"samples = {self.samples}: expected 1..{MAX_UNITS} for design lhs"
                )
            for f in self.factors:
                if f.range is None and not f.levels:
                    raise ConfigError(f"factors.{f.key}: lhs needs a range or levels")
        elif any(not f.levels for f in self.factors):
            bad = next(f.key for f in self.factors if not f.levels)
            raise ConfigError(f"factors.{bad}: design {self.design} needs levels")
        if not 0 <= self.seed < 2**63:
            raise ConfigError(f"seed = {self.seed}: expected an integer >= 0")
        if self.unit_count() > MAX_UNITS:
            raise ConfigError(f"design {self.design}: {self.unit_count()} units, at most "
                              f"{MAX_UNITS} in one study (split it, or sample it: design "
                              f"lhs)")  # fmt: skip

    def unit_count(self) -> int:
        """How many units the design makes, counted without making them."""
        if self.design == "lhs":
            return self.samples
        if self.design == "oat":
            return 1 + sum(len(f.levels) - 1 for f in self.factors)
        return math.prod(len(f.levels) for f in self.factors)


def read_study(name_or_path: str) -> tuple[Study, dict]:
    """A study file and its base scenario's TOML table; ConfigError names file and key."""
    path = find_scenario(name_or_path)
    table = read_toml(path)
    if table.pop("kind", None) != "study":
        raise ConfigError(f'{path}: not a study (expected kind = "study")')
    if table.get("trackers", None) == []:
        raise ConfigError(f"{path}: trackers = [] names no tracker; leave the key out to run "
                          "every tracker of the base")  # fmt: skip
    study = load_file(Study, path, table)
    return study, lineage_table(study.base)[1]


#: A study folder's record of the study it runs (``twin sweep``), and its schema.
STUDY_RECORD = "study.json"
RECORD_SCHEMA = "tracking-twin/study/1"


class StudyRecordError(TwinError, ValueError):
    """A study folder's study.json is missing or not a study record; the message says which."""


@dataclass(frozen=True)
class StudyRecord:
    """What a study folder says of its study: the study as run (its plain values:
    id, base, factors, design, ...), so ``--resume`` can tell it is the same."""

    study: dict

    @property
    def id(self) -> str:
        return str(self.study.get("id", ""))


def write_record(folder: Path, study: Study) -> Path:
    """``folder/study.json``: the study as run (the one writer)."""

    from twin.config import plain_values
    from twin.output import write_json

    record = {"schema": RECORD_SCHEMA, "study": plain_values(study)}
    return write_json(folder / STUDY_RECORD, record, folder)


def read_record(folder: Path) -> StudyRecord:
    """The study record of a study folder (the one reader); StudyRecordError names
    what is wrong. A record of before the schema key is read as one."""
    from twin.config import read_json_table

    path = Path(folder) / STUDY_RECORD
    missing = f"{folder} has no {STUDY_RECORD}: not a study folder"
    raw = read_json_table(path, StudyRecordError, missing)
    if not isinstance(raw.get("study"), dict):
        raise StudyRecordError(f"{path}: not a study record (no 'study' table)")
    if raw.get("schema", RECORD_SCHEMA) != RECORD_SCHEMA:
        raise StudyRecordError(f"{path}: schema {raw['schema']!r}, expected {RECORD_SCHEMA!r}")
    return StudyRecord(raw["study"])
