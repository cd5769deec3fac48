"""Scores an external tracker through its pose log: Vuforia in Unity (the
paper's method 1), a headset app, or an optical tracking system's export.

CSV with a header row: ``t`` (seconds, on the camera's clock) and the pose
``T_L_T`` either as ``qw,qx,qy,qz,x,y,z`` (metres) or as the 16 entries
``m00..m33`` of the 4x4 matrix, row-major.  Each frame takes the logged pose
nearest in time, if within ``tolerance_s``; rows without a pose (empty
cells) are logged dropouts.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from twin.interfaces import FrameSet
from twin.tools import ToolModel
from twin.trackers.base import ToolEstimate, TrackerBase, is_rigid, register
from twin.transforms import make_T, matrix_from_quat

QUATERNION = ("qw", "qx", "qy", "qz", "x", "y", "z")
MATRIX = tuple(f"m{i}{j}" for i in range(4) for j in range(4))
#: How far a logged quaternion's norm may be from 1 (a float32 log's rounding).
QUATERNION_TOLERANCE = 1e-4


@dataclass(frozen=True)
class PoseLogConfig:
    """The log file, the lens frame it reports in, and the time tolerance (s)."""

    path: str = ""
    stream: str = "color"
    tolerance_s: float = 0.010


def shown_columns(names) -> str:
    """A file's column names for a one-line message: each quoted (a newline or a
    control character in one is shown escaped), cut to 24 characters, the first 12."""
    names = list(names)
    shown = ", ".join(repr(str(n)[:24]) for n in names[:12])
    return shown + (f", ... ({len(names)} in all)" if len(names) > 12 else "")


def is_number(text: str, empty_ok: bool) -> bool:
    """Whether a cell reads as a number (or is empty where a loss is logged so)."""
    try:
        float(text)
    except ValueError:
        return empty_ok and text == ""
    return True


def read_pose_log(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Timestamps (N,) and poses (N, 4, 4), NaN for logged dropouts; ValueError
    names the line of a non-finite or repeated time, a pose that is not rigid
    (|q| off 1, a reflection), a short row or a cell that is not a number."""
    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except UnicodeDecodeError as e:
        raise ValueError(f"pose log {path}: not UTF-8 text (byte at {e.start})") from None
    if len(rows) < 2:
        raise ValueError(f"pose log {path} has no rows")
    header = rows[0]
    if "t" not in header:
        raise ValueError(f"pose log {path}: no 't' column (has: {shown_columns(sorted(header))})")
    kind = (
        QUATERNION if set(QUATERNION) <= set(header)
        else MATRIX if set(MATRIX) <= set(header) else None
    )  # fmt: skip
    if kind is None:
        raise ValueError(
            f"pose log {path}: expected columns t,{','.join(QUATERNION)} or t,m00..m33"
        )
    cols = [header.index(k) for k in ("t", *kind)]
    t = np.empty(len(rows) - 1)
    T = np.full((len(rows) - 1, 4, 4), np.nan)
    seen: dict[float, int] = {}
    for i, row in enumerate(rows[1:]):
        where = f"pose log {path} line {i + 2}"
        if len(row) < len(header):
            if any(x.strip() for k, x in enumerate(row) if k != cols[0]):  # cut mid-pose
                raise ValueError(f"{where}: {len(row)} values, expected {len(header)}")
            row = row + [""] * (len(header) - len(row))  # only its time: a logged loss
        cells = [row[c].strip() for c in cols]
        dropout = any(c == "" for c in cells[1:])
        try:
            t[i] = float(cells[0])
            v = np.zeros(len(kind)) if dropout else np.array([float(c) for c in cells[1:]])
        except ValueError:  # named by its column; what the cell holds is not echoed
            bad = next(header[c] for k, (c, x) in enumerate(zip(cols, cells, strict=True))
                       if not is_number(x, empty_ok=k > 0))  # fmt: skip
            raise ValueError(f"{where}: not a number in column {bad!r}") from None
        if not np.isfinite(t[i]):
            raise ValueError(f"{where}: t = {t[i]}: expected a finite time in s")
        if t[i] in seen:
            raise ValueError(f"{where}: t = {t[i]} repeats line {seen[t[i]]}")
        seen[t[i]] = i + 2
        if dropout:
            continue
        if not np.isfinite(v).all():
            raise ValueError(f"{where}: the pose is not finite")
        if kind is QUATERNION:
            norm = float(np.linalg.norm(v[:4]))
            if abs(norm - 1.0) > QUATERNION_TOLERANCE:
                raise ValueError(f"{where}: |q| = {norm:.6g}: expected a unit quaternion")
            T[i] = make_T(matrix_from_quat(v[:4] / norm), v[4:])
        else:
            T[i] = v.reshape(4, 4)
            if not is_rigid(T[i], tol=1e-5):
                raise ValueError(f"{where}: not a rigid transform (rotation, det +1, 0 0 0 1)")
    order = np.argsort(t)
    return t[order], T[order]


@register(
    "pose-log",
    PoseLogConfig,
    tool="image-target",
    streams=(),
    description="an external tracker's pose log (CSV), matched to frames by timestamp",
)
class PoseLogTracker(TrackerBase):
    def __init__(self, config: PoseLogConfig, model: ToolModel) -> None:
        if not config.path:
            raise ValueError("pose-log needs its log file: PoseLogConfig(path=...)")
        self.config, self.model = config, model
        self.report_stream = config.stream
        self._t, self._T = read_pose_log(config.path)

    def _track(self, frames: FrameSet) -> ToolEstimate:
        c = self.config
        i = (
            int(np.clip(np.searchsorted(self._t, frames.timestamp), 1, len(self._t) - 1))
            if len(self._t) > 1
            else 0
        )
        if len(self._t) > 1 and abs(self._t[i - 1] - frames.timestamp) < abs(
            self._t[i] - frames.timestamp
        ):
            i -= 1
        dt = abs(self._t[i] - frames.timestamp)
        if dt > c.tolerance_s:
            return ToolEstimate(
                c.stream, reason=f"no logged pose within {c.tolerance_s * 1e3:.0f} ms"
            )
        if not np.isfinite(self._T[i, 0, 0]):
            return ToolEstimate(c.stream, reason="logged dropout")
        return ToolEstimate(c.stream, self._T[i].copy(), extra={"log_dt_s": float(dt)})
