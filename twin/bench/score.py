"""An external tracker scored against a run's ground truth: its pose log matched to
the run's frames by timestamp, after an optional clock offset (found by
cross-correlating the tooltip's speed) and an optional rigid alignment of the
log's frame to the lens frame L (as ``evo_ape -a``, on each pose's origin,
tooltip and axes).

The result is a run folder like any other: the run's GT rows of one tracker,
the log's poses in place of its estimates, for ``twin.report.analysis``.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from twin.errors import TwinError
from twin.output import replacing_file, write_bytes, write_json
from twin.provenance import now
from twin.run_folder import (
    FRAME_COLUMNS,
    GT_POSE,
    POSE,
    RUN_JSON,
    RunFolderError,
    pose_from_values,
    pose_values,
    programmed_path_file,
    read_frames,
    read_rows,
    read_run,
)
from twin.tools import ToolModel

#: The name of the scored tracker in the new run folder.
EXTERNAL = "external"
#: The rate of the speed series the clock search correlates (Hz), and the longest
#: log it takes (s): a day at 200 Hz is 17 million samples.
SYNC_RATE_HZ = 200.0
MAX_SPAN_S = 86_400.0
#: A clock offset is accepted when its correlation peak is at least this strong
#: (a normalised cross-correlation, 1 for identical speeds) ...
MIN_PEAK = 0.5
#: ... and the strongest other peak (a local maximum outside the main peak's lobe,
#: where the correlation stays above half the peak) is at most this share of it
#: (else two offsets fit about as well, as a motion that repeats would: refused).
MAX_SECOND_PEAK = 0.8
#: The speed is the distance moved over this baseline (s), not frame to frame: a
#: tracker's jitter differentiated at its frame rate would swamp the motion's speed.
SMOOTH_S = 0.2
#: A log must have a pose in time (logged, or logged as lost) for at least this
#: share of the run's frames, or the score is refused: a result from a few
#: matched frames would look like a result and not be one.
MIN_MATCHED_SHARE = 0.5
#: What a scored run does not copy of its source's run.json: the source session's
#: timings, resumptions and executor.
SOURCE_ONLY = frozenset({"wall_s", "protocol_s", "real_time_factor", "start", "end",
                         "resumed", "executor", "error"})  # fmt: skip
#: The axis points of a pose the alignment fits, beside its origin and tooltip (m).
AXIS_M = 0.1


class ScoreError(TwinError, ValueError):
    """A log that cannot be scored against the run as given; the message says what
    was found and what to try."""


@dataclass(frozen=True)
class Scored:
    """What scoring did: frames matched, the clock offset (s, added to the log's
    times) and how it was found, the evidence of the speed correlation (its peak and
    the next best one, each normalised to 1), the alignment ``T_L_log`` (or None)
    and its RMS (m)."""

    frames: int
    matched: int
    offset_s: float
    T_L_log: np.ndarray | None
    align_rms: float | None
    offset_from: str = "none"
    peak: float | None = None
    second_peak: float | None = None


@dataclass(frozen=True)
class ClockMatch:
    """The speed cross-correlation's answer: the offset (s, added to the log's times),
    its peak's strength and the strongest other peak outside its lobe."""

    offset_s: float
    peak: float
    second_peak: float

    @property
    def trustworthy(self) -> bool:
        return self.peak >= MIN_PEAK and self.second_peak <= MAX_SECOND_PEAK * self.peak


def _speed(t: np.ndarray, p: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """The tooltip's speed on ``grid`` (0 where there are no samples): the distance it
    moved over ``SMOOTH_S`` (positions interpolated onto the grid), over that time.
    A difference over a fixed baseline, not per frame: a tracker's jitter
    differentiated at its frame rate would swamp the motion's speed."""
    ok = np.isfinite(p).all(axis=1) & np.isfinite(t)
    t, p = t[ok], p[ok]
    order = np.argsort(t, kind="stable")
    t, p = t[order], p[order]
    keep = np.concatenate([[True], np.diff(t) > 0])  # repeated stamps: one sample each
    t, p = t[keep], p[keep]
    if len(t) < 3:
        return np.zeros_like(grid)
    inside = (grid >= t[0]) & (grid <= t[-1])
    pos = np.column_stack([np.interp(grid, t, p[:, k]) for k in range(3)])
    h = max(1, int(round(0.5 * SMOOTH_S * SYNC_RATE_HZ)))
    v = np.zeros_like(grid)
    ends = inside[: -2 * h] & inside[2 * h :]
    moved = np.linalg.norm(pos[2 * h :] - pos[: -2 * h], axis=1)
    v[h:-h] = np.where(ends, moved * SYNC_RATE_HZ / (2 * h), 0.0)
    return v


def clock_offset(
    t_run: np.ndarray, p_run: np.ndarray, t_log: np.ndarray, p_log: np.ndarray
) -> ClockMatch:
    """The offset (s) that, added to the log's times, best lines up the tooltip's speed
    with the run's (speed needs no common frame), over every offset at which the two
    overlap at all; sub-sample by a parabola.

    Each clock is made relative to its first sample before anything else, so a log
    stamped on the Unix epoch or in .NET ticks costs what any other does; the
    correlation is an FFT's, normalised by the two series' energies."""
    t_run, t_log = np.asarray(t_run, float), np.asarray(t_log, float)
    run0, log0 = float(np.min(t_run)), float(np.min(t_log[np.isfinite(t_log)]))
    rel_run, rel_log = t_run - run0, t_log - log0
    span = max(float(np.max(rel_run)), float(np.nanmax(rel_log)))
    if span > MAX_SPAN_S:
        raise ScoreError(
            f"the log spans {np.nanmax(rel_log) / 3600:.1f} h: expected at most "
            f"{MAX_SPAN_S / 3600:.0f} h beside a run of {np.max(rel_run):.0f} s"
        )
    grid = np.arange(0.0, span + 1.0 / SYNC_RATE_HZ, 1.0 / SYNC_RATE_HZ)
    a, b = _speed(rel_run, p_run, grid), _speed(rel_log, p_log, grid)
    a, b = a - a.mean(), b - b.mean()
    energy = float(np.sqrt(np.dot(a, a) * np.dot(b, b)))
    if energy == 0:
        return ClockMatch(run0 - log0, 0.0, 0.0)
    n = 1 << int(np.ceil(np.log2(2 * len(grid))))
    corr = np.fft.irfft(np.fft.rfft(a, n) * np.conj(np.fft.rfft(b, n)), n) / energy
    lags = np.concatenate([np.arange(0, len(grid)), np.arange(-len(grid) + 1, 0)])
    corr = np.concatenate([corr[: len(grid)], corr[n - len(grid) + 1 :]])
    i = int(np.argmax(corr))
    shift = float(lags[i])
    if 0 < i < len(corr) - 1 and abs(lags[i + 1] - lags[i - 1]) == 2:
        y0, y1, y2 = corr[i - 1], corr[i], corr[i + 1]
        if y0 - 2 * y1 + y2 != 0:
            shift += 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)
    second = _second_peak(corr[np.argsort(lags)], int(np.searchsorted(np.sort(lags), lags[i])))
    # the log's time + offset = the run's: relative lag, then the clocks' own origins
    return ClockMatch(shift / SYNC_RATE_HZ + run0 - log0, float(corr[i]), second)


def _second_peak(corr: np.ndarray, i: int) -> float:
    """The highest local maximum of ``corr`` (ordered by lag) outside the lobe around
    its peak ``i``: the stretch where it stays above half the peak."""
    half = 0.5 * corr[i]
    below = np.flatnonzero(corr < half)
    lo = below[below < i].max() if (below < i).any() else 0
    hi = below[below > i].min() if (below > i).any() else len(corr) - 1
    inner = np.arange(1, len(corr) - 1)
    peaks = inner[(corr[inner] > corr[inner - 1]) & (corr[inner] >= corr[inner + 1])]
    others = peaks[(peaks < lo) | (peaks > hi)]
    return float(corr[others].max()) if len(others) else 0.0


def read_registration(path: str | Path) -> np.ndarray:
    """``T_L_log`` (4x4, metres) from ``path``: JSON ``{"T_L_log": [[...], ...]}``, or
    four lines of four numbers; ScoreError names the file when it is not a rigid
    transform (a known registration: a hand-eye or pivot calibration's result)."""
    from twin.gt_file import rigid_pose

    path = Path(path)
    if not path.is_file() or path.stat().st_size > 1 << 20:
        raise ScoreError(f"--registration {path}: expected a small JSON or text file")
    try:
        text = path.read_text(encoding="utf-8")
        value = json.loads(text).get("T_L_log") if text.lstrip().startswith("{") else [
            [float(x) for x in line.replace(",", " ").split()]
            for line in text.splitlines() if line.strip() and not line.startswith("#")
        ]  # fmt: skip
        return rigid_pose(value, f"--registration {path}")
    except (ValueError, AttributeError, UnicodeDecodeError):
        raise ScoreError(f"--registration {path}: expected a 4x4 rigid transform T_L_log (m), "
                         'as JSON {"T_L_log": [[...], ...]} or four lines of four numbers'
                         ) from None  # fmt: skip


def rigid_alignment(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """``T`` minimising |T src - dst| (Kabsch/Umeyama without scale), both (N, 3)."""
    cs, cd = src.mean(axis=0), dst.mean(axis=0)
    U, _, Vt = np.linalg.svd((src - cs).T @ (dst - cd))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, cd - R @ cs
    return T


def _nearest(t_log: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index of the nearest log time to each of ``t``, and the distance (s)."""
    i = np.clip(np.searchsorted(t_log, t), 1, max(len(t_log) - 1, 1))
    if len(t_log) == 1:
        return np.zeros(len(t), int), np.abs(t_log[0] - t)
    left = np.abs(t_log[i - 1] - t) <= np.abs(t_log[i] - t)
    j = np.where(left, i - 1, i)
    return j, np.abs(t_log[j] - t)


def score_log(
    run_dir: Path,
    t_log: np.ndarray,
    T_log: np.ndarray,
    out: Path,
    tracker: str | None = None,
    align: bool = False,
    sync: bool = False,
    tolerance_s: float | None = None,
    source: dict | None = None,
    t_offset: float | None = None,
    registration: np.ndarray | None = None,
    align_on: str | None = None,
) -> Scored:
    """Write ``out`` (a run folder): the GT rows of ``tracker`` (default the run's first)
    in ``run_dir`` with the log's poses as the estimate of tracker ``external``.

    The log's times are taken as they are, plus ``t_offset`` (s) when known, or the
    offset ``sync`` finds (refused when its evidence is weak or ambiguous).  Without
    either, a log whose tooltip speed lines up with the run's only at another offset
    is refused, and so is one that has a pose in time for fewer than
    ``MIN_MATCHED_SHARE`` of the run's frames: ScoreError says what was found.

    ``align_on`` (a part of the run: ``static``, ``dynamic``, a static configuration's
    name, or ``A:B`` seconds on the run's clock) fits the alignment on that part's
    frames alone and scores the rest, as evo's ``--n_to_align`` registers on the
    first poses: an error of the tracker outside that part stays in the TRE."""
    if sync and t_offset is not None:
        raise ScoreError("--sync finds the clock offset and --t-offset gives it: use one")
    if (align or align_on) and registration is not None:
        raise ScoreError("--align fits the log's frame and --registration gives it: use one")
    if align and align_on:
        raise ScoreError("--align fits on every frame and --align-on on a part: use one")
    run = read_run(run_dir)
    tracker = tracker or next(iter(run.trackers))
    if tracker not in run.trackers:
        known = ", ".join(run.trackers)
        raise RunFolderError(f"--tracker {tracker!r}: the run has {known}")
    cols = read_frames(run_dir)
    header, rows = read_rows(run_dir)
    mine = cols["tracker"] == tracker
    rows = [r for r, m in zip(rows, mine, strict=True) if m]
    t = cols["t"][mine]
    part = None if align_on is None else part_of(align_on, cols, mine)
    gt = pose_from_values(np.column_stack([cols[c][mine] for c in GT_POSE]))
    model = ToolModel.named(run.trackers[tracker].tool)
    tip_gt = gt[:, :3, :3] @ model.tip + gt[:, :3, 3]
    tip_log = T_log[:, :3, :3] @ model.tip + T_log[:, :3, 3]
    if tolerance_s is None:  # half the run's frame period
        tolerance_s = 0.5 * float(np.median(np.diff(np.unique(t)))) if len(t) > 1 else 0.02
    match = clock_offset(t, tip_gt, t_log, tip_log)
    if t_offset is not None:
        offset, how = float(t_offset), "given"
    elif sync:
        if not match.trustworthy:
            raise ScoreError(_weak(match))
        offset, how = match.offset_s, "found"
    else:
        offset, how = 0.0, "none"
        if match.trustworthy and abs(match.offset_s) > tolerance_s:
            raise ScoreError(
                f"the log's clock disagrees with the run's: its tooltip speed lines up "
                f"{match.offset_s:+.3f} s later (correlation {match.peak:.2f}, next "
                f"{match.second_peak:.2f}); pass --sync, or --t-offset {match.offset_s:.3f} "
                "if that is the known offset"
            )
    t_log = t_log + offset
    j, dt = _nearest(t_log, t)
    in_time = dt <= tolerance_s
    if in_time.mean() < MIN_MATCHED_SHARE:
        raise ScoreError(
            f"{int(in_time.sum())} of {len(t)} frames have a logged pose within "
            f"{tolerance_s * 1e3:.0f} ms (need {MIN_MATCHED_SHARE:.0%}): the log covers "
            f"{np.nanmin(t_log):.6g} to {np.nanmax(t_log):.6g} s after the offset "
            f"({offset:+.6g} s, {how}), the run {t.min():.6g} to {t.max():.6g} s; "
            + ("check the log's format and units" if sync or t_offset is not None
               else "pass --sync, or --t-offset S for a known offset")
        )  # fmt: skip
    est = T_log[j].copy()
    est[~in_time] = np.nan
    T_L_log, align_rms = None, None
    if registration is not None:  # known: a constant error of the tracker stays in the TRE
        T_L_log = np.asarray(registration, float)
        est = np.einsum("ij,njk->nik", T_L_log, est)
    if align or part is not None:
        both = np.isfinite(est[:, 0, 0]) & np.isfinite(gt[:, 0, 0])
        if part is not None:
            both &= part
        if both.sum() < 3:
            option = "--align" if part is None else f"--align-on {align_on}"
            raise ScoreError(f"{option}: {both.sum()} frames with both poses, need 3")
        # each pose's origin, tooltip and two axis points: the tools' orientations
        # pin the rotation, which origins alone (a few cm apart) leave loose
        body = np.array([[0.0, 0.0, 0.0], model.tip, [AXIS_M, 0.0, 0.0], [0.0, AXIS_M, 0.0]])

        def points(P: np.ndarray) -> np.ndarray:
            return (P[:, None, :3, :3] @ body[None, :, :, None])[..., 0] + P[:, None, :3, 3]

        T_L_log = rigid_alignment(points(est[both]).reshape(-1, 3), points(gt[both]).reshape(-1, 3))
        est = np.einsum("ij,njk->nik", T_L_log, est)
        align_rms = float(
            np.sqrt(np.mean(np.sum((est[both, :3, 3] - gt[both, :3, 3]) ** 2, axis=1)))
        )
    if part is not None:  # the frames the alignment was fitted on score nothing
        rows = [r for r, fitted in zip(rows, part, strict=True) if not fitted]
        est, dt, in_time = est[~part], dt[~part], in_time[~part]
    scored = Scored(len(rows), int(np.isfinite(est[:, 0, 0]).sum()), offset, T_L_log,
                    align_rms, how, match.peak, match.second_peak)  # fmt: skip
    info = {"scored_from": str(run_dir), "tracker_gt": tracker, "frames": scored.frames,
            "matched": scored.matched, "in_time": int(in_time.sum()),
            "clock_offset_s": offset, "clock_offset_from": how,
            "speed_correlation": {"peak": match.peak, "second_peak": match.second_peak,
                                  "best_offset_s": match.offset_s},
            "T_L_log": None if T_L_log is None else T_L_log.tolist(), "align_rms_m": align_rms,
            "registration": "given" if registration is not None
            else "fitted" if align or part is not None else None,
            "aligned_on": align_on, "aligned_frames": None if part is None else int(part.sum()),
            "tolerance_s": tolerance_s, **(source or {})}  # fmt: skip
    _write(out, Path(run_dir), run.raw, tracker, header, rows, est, dt, tolerance_s, model,
           source or {}, info)  # fmt: skip
    return scored


def part_of(spec: str, cols: dict[str, np.ndarray], mine: np.ndarray) -> np.ndarray:
    """The frames of ``mine`` in a part of the run (``static``, ``dynamic``, a static
    configuration's name, or ``A:B`` seconds on the run's clock); ScoreError names the
    parts there are when ``spec`` is none of them, or leaves no frame to score."""
    t, phase, config = cols["t"][mine], cols["phase"][mine], cols["config"][mine]
    configs = list(dict.fromkeys(config[phase == "static"]))
    if spec in ("static", "dynamic"):
        part = phase == spec
    elif spec in configs:
        part = (phase == "static") & (config == spec)
    elif ":" in spec:
        try:
            a, b = (float(x) for x in spec.split(":"))
        except ValueError:
            a = b = float("nan")
        if not (np.isfinite(a) and np.isfinite(b) and a < b):
            raise ScoreError(f"--align-on {spec}: expected A:B, two times in s with A < B")
        part = (t >= a) & (t <= b)
    else:
        raise ScoreError(f"--align-on {spec!r}: expected static, dynamic, a configuration ("
                         f"{', '.join(configs) or 'none'}) or A:B seconds on the run's clock "
                         f"({t.min():.6g} to {t.max():.6g} s)")  # fmt: skip
    if not part.any():
        raise ScoreError(f"--align-on {spec}: no frame of the run is in it")
    if part.all():
        raise ScoreError(f"--align-on {spec}: every frame of the run is in it, none is left "
                         "to score: --align fits on every frame")  # fmt: skip
    return part


def _weak(match: ClockMatch) -> str:
    why = (
        f"its peak is weak ({match.peak:.2f}, need {MIN_PEAK})" if match.peak < MIN_PEAK
        else f"two offsets fit about as well (peak {match.peak:.2f}, another "
             f"{match.second_peak:.2f}: a motion that repeats?)"
    )  # fmt: skip
    return (f"--sync: the tooltip's speed gives no clear clock offset: {why}; the best is "
            f"{match.offset_s:+.3f} s. Give a known offset with --t-offset S")  # fmt: skip


def _cells(names: tuple[str, ...], values: np.ndarray) -> dict[str, str]:
    return {c: f"{v:.12g}" if np.isfinite(v) else "" for c, v in zip(names, values, strict=True)}


def _write(
    out, source_dir, meta, tracker, header, rows, est, dt, tolerance_s, model, source, info
) -> None:
    """The scored run folder: run.json (the source's, with tracker ``external`` and the
    scoring's ``info``) and frames.csv (the source's GT rows, the log's poses as the
    estimate)."""
    blank = {c for c in FRAME_COLUMNS if c.startswith(("p", "uv", "gt_uv")) and c != "phase"}
    blank |= {"fre", "reproj_px", "n_markers", "track_ms"}
    index = {c: header.index(c) for c in FRAME_COLUMNS}
    (out / "trajectories").mkdir(parents=True, exist_ok=True)
    units: list[str] = []
    rows_of: dict[str, int] = {}
    with replacing_file(out / "frames.csv", out, durable=True, newline="") as f:
        w = csv.writer(f)
        w.writerow(FRAME_COLUMNS)
        for row, T, d in zip(rows, est, dt, strict=True):
            values = {c: row[i] for c, i in index.items()}
            values.update(dict.fromkeys(blank, ""), tracker=EXTERNAL)
            found = bool(np.isfinite(T[0, 0]))
            values["detected"] = int(found)
            late = f"no logged pose within {tolerance_s * 1e3:.0f} ms"
            values["reason"] = "" if found else late if d > tolerance_s else "logged as lost"
            values.update(_cells(POSE, np.asarray(pose_values(T if found else None))))
            tip = T[:3, :3] @ model.tip + T[:3, 3] if found else np.full(3, np.nan)
            values.update(_cells(("tip_x", "tip_y", "tip_z"), tip))
            w.writerow([values[c] for c in FRAME_COLUMNS])
            phase = values["phase"]
            unit = f"{EXTERNAL}/{phase}" + ("" if phase == "dynamic" else f"/{values['config']}")
            if unit not in units:
                units.append(unit)
            rows_of[unit] = rows_of.get(unit, 0) + 1
    entry = {**meta["trackers"][tracker], "settings": source}
    # the source run's provenance stays (scenario, seed, rig, camera); its timings and
    # its session's notes are the source's, not this scoring's
    kept = {k: v for k, v in meta.items() if k not in SOURCE_ONLY}
    log = source.get("pose_log", "the log")
    new_meta = {**kept, "trackers": {EXTERNAL: entry}, "groups": {EXTERNAL: EXTERNAL},
                "description": f"{log}, scored against the ground truth of {tracker} in "
                f"{info['scored_from']}", "status": "complete", "start": now(), "end": now(),
                "units": units, "completed_units": units, "unit_rows": rows_of,
                "score": info}  # fmt: skip
    write_json(out / RUN_JSON, new_meta, out, durable=True)
    programmed = programmed_path_file(source_dir, tracker)
    if programmed.is_file():  # the dynamic phase's GT path, for THD
        write_bytes(programmed_path_file(out, EXTERNAL), programmed.read_bytes(), out)
