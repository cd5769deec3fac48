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
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from twin.run_folder import (
    FRAME_COLUMNS,
    GT_POSE,
    POSE,
    RunFolderError,
    pose_from_values,
    pose_values,
    read_frames,
    read_meta,
    read_rows,
)
from twin.tools import ToolModel

#: The name of the scored tracker in the new run folder.
EXTERNAL = "external"
#: Offsets the speed cross-correlation searches (s).
MAX_OFFSET_S = 5.0
SYNC_RATE_HZ = 200.0
#: The axis points of a pose the alignment fits, beside its origin and tooltip (m).
AXIS_M = 0.1


@dataclass(frozen=True)
class Scored:
    """What scoring did: frames matched, the clock offset (s, added to the log's
    times), the alignment ``T_L_log`` (or None) and its RMS (m)."""

    frames: int
    matched: int
    offset_s: float
    T_L_log: np.ndarray | None
    align_rms: float | None


def _speed(t: np.ndarray, p: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """The speed |dp/dt| of the finite samples, on ``grid`` (0 outside them)."""
    ok = np.isfinite(p).all(axis=1)
    t, p = t[ok], p[ok]
    if len(t) < 3:
        return np.zeros_like(grid)
    v = np.linalg.norm(np.gradient(p, t, axis=0), axis=1)
    return np.interp(grid, t, v, left=0.0, right=0.0)


def clock_offset(
    t_run: np.ndarray, p_run: np.ndarray, t_log: np.ndarray, p_log: np.ndarray
) -> float:
    """The offset (s) that, added to the log's times, best lines up the tooltip's speed
    with the run's (speed needs no common frame); sub-sample by a parabola."""
    lo, hi = (
        min(t_run.min(), t_log.min()) - MAX_OFFSET_S,
        max(t_run.max(), t_log.max()) + MAX_OFFSET_S,
    )
    grid = np.arange(lo, hi, 1.0 / SYNC_RATE_HZ)
    a, b = _speed(t_run, p_run, grid), _speed(t_log, p_log, grid)
    a, b = a - a.mean(), b - b.mean()
    lags = np.arange(-int(MAX_OFFSET_S * SYNC_RATE_HZ), int(MAX_OFFSET_S * SYNC_RATE_HZ) + 1)
    corr = np.array(
        [
            np.dot(a[max(k, 0) : len(a) + min(k, 0)], b[max(-k, 0) : len(b) - max(k, 0)])
            for k in lags
        ]
    )
    i = int(np.argmax(corr))
    shift = float(lags[i])
    if 0 < i < len(lags) - 1:
        y0, y1, y2 = corr[i - 1], corr[i], corr[i + 1]
        if y0 - 2 * y1 + y2 != 0:
            shift += 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)
    return shift / SYNC_RATE_HZ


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
) -> Scored:
    """Write ``out`` (a run folder): the GT rows of ``tracker`` (default the run's first)
    in ``run_dir`` with the log's poses as the estimate of tracker ``external``."""
    meta = read_meta(run_dir)
    tracker = tracker or next(iter(meta["trackers"]))
    if tracker not in meta["trackers"]:
        known = ", ".join(meta["trackers"])
        raise RunFolderError(f"--tracker {tracker!r}: the run has {known}")
    cols = read_frames(run_dir)
    header, rows = read_rows(run_dir)
    mine = cols["tracker"] == tracker
    rows = [r for r, m in zip(rows, mine, strict=True) if m]
    t = cols["t"][mine]
    gt = pose_from_values(np.column_stack([cols[c][mine] for c in GT_POSE]))
    model = ToolModel.named(meta["trackers"][tracker]["tool"])
    tip_gt = gt[:, :3, :3] @ model.tip + gt[:, :3, 3]
    tip_log = T_log[:, :3, :3] @ model.tip + T_log[:, :3, 3]
    offset = clock_offset(t, tip_gt, t_log, tip_log) if sync else 0.0
    t_log = t_log + offset
    if tolerance_s is None:  # half the run's frame period
        tolerance_s = 0.5 * float(np.median(np.diff(np.unique(t)))) if len(t) > 1 else 0.02
    j, dt = _nearest(t_log, t)
    est = T_log[j].copy()
    est[dt > tolerance_s] = np.nan
    T_L_log, align_rms = None, None
    if align:
        both = np.isfinite(est[:, 0, 0]) & np.isfinite(gt[:, 0, 0])
        if both.sum() < 3:
            raise RunFolderError(f"--align: {both.sum()} frames with both poses, need 3")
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
    scored = Scored(len(t), int(np.isfinite(est[:, 0, 0]).sum()), offset, T_L_log, align_rms)
    info = {"scored_from": str(run_dir), "tracker_gt": tracker, "frames": scored.frames,
            "matched": scored.matched, "clock_offset_s": offset,
            "T_L_log": None if T_L_log is None else T_L_log.tolist(), "align_rms_m": align_rms,
            "tolerance_s": tolerance_s, **(source or {})}  # fmt: skip
    _write(out, Path(run_dir), meta, tracker, header, rows, est, dt, tolerance_s, model,
           source or {}, info)  # fmt: skip
    return scored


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
    with open(out / "frames.csv", "w", newline="") as f:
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
    entry = {**meta["trackers"][tracker], "settings": source}
    new_meta = {**meta, "trackers": {EXTERNAL: entry}, "groups": {EXTERNAL: EXTERNAL},
                "status": "complete", "completed_units": units, "score": info}  # fmt: skip
    (out / "run.json").write_text(json.dumps(new_meta, indent=1))
    programmed = source_dir / "trajectories" / f"{tracker}_dynamic_programmed.csv"
    if programmed.is_file():  # the dynamic phase's GT path, for THD
        shutil.copyfile(programmed, out / "trajectories" / f"{EXTERNAL}_dynamic_programmed.csv")
