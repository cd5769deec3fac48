"""Fitting a realistic rig to a reference (``twin calibrate``): a handful of
physical magnitudes of the ``[realism]`` table (and of a tracker's own camera
model), each kept inside its documented range, chosen so that the twin's
cells come closest to the reference's, the paper's or a real run's.  Never a
per-cell factor: every cell moves only through the physics.

The objective is the mean soft-L1 loss of the log ratio of the twin's cells
(their median over a few rig instances) to the reference's: quadratic near
a match, linear far from it, so a cell that no magnitude within its range
reaches (the paper's TOE, see docs/scenarios.md) cannot drag the others.  Every evaluation uses
the same rig seeds and run seed (common random numbers), so two candidates
differ only by their magnitudes.  The evaluation itself (run the protocol,
analyse, read the cells) is given by the caller, so this module stays a
protocol on a backend.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from twin.config import ConfigError, plain_values
from twin.realism import PLAUSIBLE

if TYPE_CHECKING:  # the CLI reads the defaults at start-up: scipy and the scenario later
    from twin.bench_scenario import BenchScenario


@dataclass(frozen=True)
class Magnitude:
    """One fitted magnitude: ``realism.<source>.<key>`` or ``trackers.<name>.settings.<key>``
    (the dotted keys of a study's factors), with the bounds of its documented range
    (SI units, as in the scenario file)."""

    path: str
    low: float
    high: float

    def __post_init__(self) -> None:
        if self.path.startswith("trackers."):
            tracker_setting(self.path)
        if not self.low < self.high:
            raise ConfigError(f"{self.path}: bounds {self.low}, {self.high} must rise")


def tracker_setting(path: str) -> tuple[str, str]:
    """(tracker, setting) of ``trackers.<name>.settings.<key>``; ConfigError for any other
    spelling, naming the right one."""
    parts = path.split(".")
    if len(parts) == 4 and parts[2] == "settings":
        return parts[1], parts[3]
    hint = f"; write trackers.{parts[1]}.settings.{parts[2]}" if len(parts) == 3 else ""
    raise ConfigError(f"{path}: a tracker's setting is trackers.<name>.settings.<key>, as in a "
                      f"study{hint}")  # fmt: skip


#: The documented range of each tracker setting a fit may move (an SDK's own camera
#: model: Vuforia's field of view about the D435i colour camera's 69.4 deg).
TRACKER_RANGES: dict[str, tuple[float, float]] = {
    "trackers.image-target.settings.assumed_hfov_deg": (60.0, 75.0),
}

#: The default magnitudes for a fit on the static tables: those the paper's
#: static cells are most sensitive to (docs/scenarios.md gives the ranges).
STATIC_DEFAULT = (
    "realism.leds.die_offset_sd",
    "realism.camera.principal_sd_px",
    "realism.camera.lens_rotation_sd",
    "realism.depth.bias_sd",
    "realism.gt.common_share",
    "trackers.image-target.settings.assumed_hfov_deg",
)


def documented_range(path: str) -> tuple[float, float]:
    """The documented plausible range of a magnitude (``twin.realism.PLAUSIBLE``,
    ``TRACKER_RANGES``)."""
    key = path.removeprefix("realism.")
    if key != path and key in PLAUSIBLE:
        return PLAUSIBLE[key]
    if path in TRACKER_RANGES:
        return TRACKER_RANGES[path]
    known = [f"realism.{k}" for k in PLAUSIBLE] + list(TRACKER_RANGES)
    raise ConfigError(
        f"{path}: no documented range; give its bounds as {path}=LOW:HIGH, or one of "
        + ", ".join(known)
    )


def parse_magnitudes(spec: str) -> list[Magnitude]:
    """Magnitudes from a comma list of ``path`` (its documented range) or
    ``path=LOW:HIGH`` (SI units, as in the scenario file)."""
    out: list[Magnitude] = []
    for item in (s.strip() for s in spec.split(",")):
        if not item:
            continue
        path, _, bounds = item.partition("=")
        path = path.strip()
        if bounds:
            low, sep, high = bounds.partition(":")
            try:
                low_f, high_f = float(low), float(high)
            except ValueError:
                low_f = high_f = float("nan")
            if not sep or not (np.isfinite(low_f) and np.isfinite(high_f)):
                raise ConfigError(f"{item}: expected {path}=LOW:HIGH with two numbers")
            out.append(Magnitude(path, low_f, high_f))
        else:
            out.append(Magnitude(path, *documented_range(path)))
    paths = [m.path for m in out]
    if not out or len(set(paths)) < len(paths):
        raise ConfigError(f"{spec!r}: expected a comma list of distinct magnitudes")
    return out


STATIC_MAGNITUDES = tuple(parse_magnitudes(",".join(STATIC_DEFAULT)))


def get(scenario: BenchScenario, path: str) -> float:
    """The current value of a magnitude in ``scenario``."""
    head = path.split(".", 1)[0]
    if head == "realism" and path.count(".") == 2:
        _, name, key = path.split(".")
        return float(getattr(getattr(scenario.realism, name), key))
    if head == "trackers":
        name, key = tracker_setting(path)
        run = next((r for r in scenario.trackers if r.name == name), None)
        if run is None:
            raise ConfigError(f"{path}: the scenario runs no tracker {name!r}")
        return float(run.settings.get(key, np.nan))
    raise ConfigError(f"{path}: expected realism.<source>.<key> or trackers.<name>.settings.<key>")


def apply(scenario: BenchScenario, values: dict[str, float]) -> BenchScenario:
    """``scenario`` with the magnitudes set (the realism sources they belong to on)."""
    realism, runs = scenario.realism, list(scenario.trackers)
    for path, value in values.items():
        head, name, key = path.split(".", 2)
        if head == "trackers":
            name, key = tracker_setting(path)
        if head == "realism":
            group = getattr(realism, name)
            if key not in {f.name for f in fields(group)}:
                raise ConfigError(f"{path}: {name} has no {key!r}")
            realism = replace(realism, **{name: replace(group, enabled=True, **{key: value})})
        else:
            runs = [replace(r, settings={**r.settings, key: value}) if r.name == name else r
                    for r in runs]  # fmt: skip
    return replace(scenario, realism=realism, trackers=tuple(runs))


#: The static cells a fit on the static tables scores: the norms (a signed component
#: near zero would make its log ratio jump) per configuration and overall.  Not TJM:
#: a spread estimated from the few frames a fit can afford per evaluation is noise.
STATIC_METRICS = ("tre", "toe", "fle", "fre")


def static_pairs(
    cells: Sequence, metrics: Sequence[str] = STATIC_METRICS
) -> list[tuple[float, float]]:
    """(twin, reference) of the static norms of ``metrics`` among ``twin.report.paper.Cell``s."""
    return [(c.twin, c.paper) for c in cells if c.metric in metrics and c.twin is not None]


def soft_l1(x: float) -> float:
    """``2 (sqrt(1 + x^2) - 1)``: x^2 near 0, 2|x| far out (scipy's least_squares loss)."""
    return float(2.0 * (np.sqrt(1.0 + x * x) - 1.0))


def log_ratio_objective(pairs: Sequence[tuple[float, float]]) -> float:
    """Mean soft-L1 loss of the log ratio of (twin, reference) pairs; a sign mismatch
    adds a log ratio of 1 (a factor e) to its magnitudes'."""
    terms = []
    for twin, ref in pairs:
        if ref == 0 or not np.isfinite(twin):
            continue
        r = abs(twin / ref) if twin != 0 else 1e-3
        terms.append(soft_l1(abs(np.log(r)) + (1.0 if twin * ref < 0 else 0.0)))
    return float(np.mean(terms)) if terms else float("inf")


class _Budget(Exception):
    """The evaluations allowed are spent."""


@dataclass
class Fit:
    """The fitted magnitudes, the objective before and after, every evaluation."""

    values: dict[str, float]
    start: dict[str, float]
    objective: float
    start_objective: float
    history: list[tuple[dict[str, float], float]] = field(default_factory=list)


def start_unit(scenario: BenchScenario, magnitudes: Sequence[Magnitude]) -> np.ndarray:
    """Where a fit starts, in the unit cube of the bounds: each magnitude's value in
    ``scenario`` clipped into its bounds, the middle for one the scenario does not set."""
    low = np.array([m.low for m in magnitudes])
    span = np.array([m.high - m.low for m in magnitudes])
    u0 = np.clip((np.array([get(scenario, m.path) for m in magnitudes]) - low) / span, 0.0, 1.0)
    return np.where(np.isfinite(u0), u0, 0.5)


def values_at(magnitudes: Sequence[Magnitude], u: np.ndarray) -> dict[str, float]:
    """The magnitudes' values (SI units) at the point ``u`` of the unit cube (clipped)."""
    low = np.array([m.low for m in magnitudes])
    x = low + np.clip(u, 0.0, 1.0) * (np.array([m.high for m in magnitudes]) - low)
    return {m.path: float(v) for m, v in zip(magnitudes, x, strict=True)}


def fit(
    scenario: BenchScenario,
    magnitudes: Sequence[Magnitude],
    evaluate: Callable[[BenchScenario], float],
    max_evaluations: int = 20,
    seed: int = 0,
) -> Fit:
    """Minimise ``evaluate(apply(scenario, values))`` over the magnitudes within their
    bounds, in at most ``max_evaluations`` evaluations: the start, a scrambled Sobol
    scatter over the unit cube of the bounds (``seed``), then Powell's method from the
    best point."""
    from scipy.optimize import minimize
    from scipy.stats import qmc

    if max_evaluations < 1:
        raise ConfigError(f"evaluations = {max_evaluations}: expected >= 1")
    u0 = start_unit(scenario, magnitudes)
    history: list[tuple[dict[str, float], float]] = []
    seen: dict[tuple, float] = {}

    def f(u: np.ndarray) -> float:
        key = tuple(np.round(np.clip(u, 0.0, 1.0), 6))
        if key not in seen:  # Powell revisits its points: a run is made once
            if len(history) >= max_evaluations:
                raise _Budget
            values = values_at(magnitudes, u)
            seen[key] = evaluate(apply(scenario, values))
            history.append((values, seen[key]))
        return seen[key]

    try:
        f(u0)
        # The cells jump where a detection or a labelling flips, so the objective is
        # rough: scatter a third of the budget over the box (scrambled Sobol), then
        # polish the best point found with Powell's method.
        scatter = max_evaluations // 3
        if scatter:
            sobol = qmc.Sobol(len(magnitudes), scramble=True, seed=seed)
            # the first points of a power-of-2 draw (scipy warns of a draw of any other size)
            for u in sobol.random(1 << (scatter - 1).bit_length())[:scatter]:
                f(u)
        best = min(seen, key=seen.get)
        minimize(f, np.array(best), method="Powell", bounds=[(0.0, 1.0)] * len(magnitudes),
                 options={"maxfev": 20 * max_evaluations, "xtol": 0.01, "ftol": 1e-4})  # fmt: skip
    except _Budget:
        pass
    best_values, best = min(history, key=lambda h: h[1])
    return Fit(best_values, values_at(magnitudes, u0), best, history[0][1], history)


def scenario_table(scenario: BenchScenario) -> dict:
    """A bench scenario as the table of its TOML file (None and empty values left out)."""
    table = {"kind": "bench", **plain_values(scenario, drop_none=True)}
    return {k: v for k, v in table.items() if v not in ({}, [], "")}


def write_profile(scenario: BenchScenario, path: Path) -> Path:
    """A fitted profile as a bench scenario file (TOML) at ``path``, whole or not at all."""
    import tomli_w

    from twin.output import write_text

    write_text(path, tomli_w.dumps(scenario_table(scenario)))
    return path
