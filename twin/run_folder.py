"""A run folder: ``run.json`` (metadata), ``frames.csv`` (one row per tracker
and frame, flushed as it goes), ``trajectories/`` (TUM files and the
programmed paths).  SI units; quaternions (w, x, y, z) in the CSV, converted
to TUM's (x, y, z, w) on write.
"""

from __future__ import annotations

import csv
import json
import os
import platform
import shutil
import subprocess
import sys
from collections.abc import Iterable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from twin.config import plain_values
from twin.errors import TwinError, UsageError
from twin.output import (
    LOCK,
    lock_folder,
    not_an_input,
    open_append,
    replacing,
    replacing_file,
    sync,
    write_text,
)
from twin.transforms import matrix_from_quat, quat_from_matrix

#: Markers with their own columns in frames.csv (p0..p3, uv0..uv3, gt_uv0..gt_uv3).
N_MARKERS = 4
POSE = ("qw", "qx", "qy", "qz", "x", "y", "z")
GT_POSE = tuple(f"gt_{c}" for c in POSE)
FRAME_COLUMNS = (
    ("tracker", "phase", "config", "frame", "t", "stream", "detected", "reason")
    + POSE
    + GT_POSE
    + ("tip_x", "tip_y", "tip_z", "gt_tip_x", "gt_tip_y", "gt_tip_z")
    + ("fre", "reproj_px", "n_markers", "track_ms")
    + tuple(f"p{i}_{a}" for i in range(N_MARKERS) for a in "xyz")
    + tuple(f"uv{i}_{a}" for i in range(N_MARKERS) for a in "uv")
    + tuple(f"gt_uv{i}_{a}" for i in range(N_MARKERS) for a in "uv")
)


def now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def pose_values(T: np.ndarray | None) -> list[float]:
    """qw, qx, qy, qz, x, y, z of a 4x4 pose (NaN without one, or for an unknown NaN pose)."""
    if T is None or not np.isfinite(T).all():
        return [float("nan")] * 7
    return [*quat_from_matrix(T[:3, :3]), *T[:3, 3]]


def pose_from_values(v: np.ndarray) -> np.ndarray:
    """(N, 7) qw..z rows to (N, 4, 4) poses, NaN rows to NaN poses."""
    v = np.asarray(v, float).reshape(-1, 7)
    out = np.full((len(v), 4, 4), np.nan)
    ok = np.isfinite(v).all(axis=1)
    if ok.any():
        out[ok] = np.eye(4)
        out[ok, :3, :3] = matrix_from_quat(v[ok, :4])
        out[ok, :3, 3] = v[ok, 4:]
    return out


def machine() -> dict:
    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cores": os.cpu_count(),
        "python": sys.version.split()[0],
    }


def git_revision() -> str:
    """The checkout's commit, with ``+dirty`` when it has uncommitted changes;
    "unknown" outside a git checkout (an installed wheel)."""

    def git(*args: str) -> str:
        out = subprocess.run(
            ["git", *args], capture_output=True, text=True, timeout=5, cwd=Path(__file__).parent
        )
        return out.stdout.strip() if out.returncode == 0 else ""

    try:
        rev = git("rev-parse", "HEAD")
        if not rev:
            return "unknown"
        return rev + ("+dirty" if git("status", "--porcelain", "--untracked-files=no") else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def versions() -> dict:
    """The installed versions of the project and what its results depend on (from the
    package metadata: nothing is imported)."""
    from importlib.metadata import PackageNotFoundError, version

    def of(dist: str) -> str:
        try:
            return version(dist)
        except PackageNotFoundError:
            return "not installed"

    return {
        "twin": of("tracking-twin"),
        "mujoco": of("mujoco"),
        "numpy": np.__version__,
        "scipy": of("scipy"),
        "opencv": of("opencv-python-headless"),
    }


def json_settings(config: object) -> dict:
    """A settings dataclass as JSON values (tuples become lists, paths strings)."""
    return plain_values(config)


class ResumeError(TwinError, ValueError):
    """A run folder that cannot be resumed; the message says why."""


class RunWriter:
    """Writes a run folder; rows reach the disk at every flush (no data is lost on Ctrl-C)."""

    def __init__(self, out: Path, metadata: dict, append: bool = False) -> None:
        self.out = Path(out)
        (self.out / "trajectories").mkdir(parents=True, exist_ok=True)
        lock_folder(self.out)
        self.metadata = metadata if append else {**metadata, "start": now(), "status": "running"}
        self.metadata["status"] = "running"
        self._write_meta()
        if not append:
            write_text(self.out / "frames.csv", ",".join(FRAME_COLUMNS) + "\r\n", self.out)
        self._file = open_append(self.out / "frames.csv", self.out)
        self._csv = csv.writer(self._file)
        self._rows: dict[str, int] = {}  # rows written by this process, per unit
        shutil.rmtree(self.out / PARTS, ignore_errors=True)  # a stopped run's cut units

    @classmethod
    def resume(cls, out: Path, scenario_id: str) -> RunWriter:
        """Reopen a stopped run: keep the rows of its completed units, drop the rest."""
        out = Path(out)
        lock_folder(out)
        try:
            meta = read_meta(out)
        except RunFolderError:
            raise ResumeError(f"--resume {out}: no readable run.json, not a run folder") from None
        if meta.get("scenario") != scenario_id:
            raise ResumeError(
                f"--resume {out}: it ran {meta.get('scenario')!r}, not {scenario_id!r}"
            )
        if meta.get("status") == "complete":
            raise ResumeError(f"--resume {out}: the run is complete; nothing to resume")
        try:
            header, body = read_rows(out)
        except RunFolderError:  # nothing of it is readable: every unit runs again
            header, body = list(FRAME_COLUMNS), []
        i_tracker, i_phase, i_config = (header.index(c) for c in ("tracker", "phase", "config"))
        # a row cut by the interruption is dropped; a unit done with no rows left runs again
        units = [
            _unit_of(meta, r[i_tracker], r[i_phase], r[i_config])
            for r in body
            if len(r) == len(header)
        ]
        done = [u for u in meta.get("completed_units", []) if _whole(meta, u, units.count(u))]
        kept = [r for r, u in zip((r for r in body if len(r) == len(header)), units, strict=True)
                if u in done]  # fmt: skip
        with replacing_file(out / "frames.csv", out, durable=True, newline="") as f:
            w = csv.writer(f)
            w.writerow(FRAME_COLUMNS)
            w.writerows([[r[header.index(c)] for c in FRAME_COLUMNS] for r in kept])
        meta["completed_units"] = done
        meta["unit_rows"] = {u: n for u, n in meta.get("unit_rows", {}).items() if u in done}
        meta.setdefault("resumed", []).append(now())
        return cls(out, meta, append=True)

    def unit_done(self, key: str) -> None:
        """Record a completed unit (a configuration, or the dynamic loop) and its row
        count, once its rows are on disk."""
        sync(self._file)
        self.metadata.setdefault("completed_units", []).append(key)
        self.metadata.setdefault("unit_rows", {})[key] = self._rows.get(key, 0)
        self._write_meta()

    def _write_meta(self) -> None:
        write_text(self.out / "run.json", json.dumps(self.metadata, indent=1), self.out,
                   durable=True)  # fmt: skip

    def _count(self, row: list) -> None:
        unit = _unit_of(self.metadata, *(row[i] for i in _UNIT_COLUMNS))
        self._rows[unit] = self._rows.get(unit, 0) + 1

    def row(self, values: dict) -> None:
        row = frame_row(values)
        self._count(row)
        self._csv.writerow(row)

    def flush(self) -> None:
        self._file.flush()

    def save_path(self, name: str, points: np.ndarray) -> None:
        save_programmed_path(self.out, name, points)

    def warn(self, text: str) -> None:
        print(text, file=sys.stderr)

    def take_part(self, key: str) -> dict:
        """A worker's finished unit: its rows appended here, the unit recorded as done,
        its part removed; its ``protocol_s`` and ``warnings``."""
        csv_path, json_path = part_paths(self.out, key)
        with open(csv_path, newline="") as f:
            for row in csv.reader(f):
                self._count(row)
                self._csv.writerow(row)
        summary = json.loads(json_path.read_text())
        self.unit_done(key)
        csv_path.unlink()
        json_path.unlink()
        return summary

    def take_partial_parts(self) -> None:
        """The rows of units cut short (Ctrl-C, a failure), as the in-process run keeps
        them; not recorded as done, so a resume runs those units again."""
        folder = self.out / PARTS
        for path in sorted(folder.glob("*.csv")) if folder.is_dir() else ():
            with open(path, newline="") as f:
                self._csv.writerows(r for r in csv.reader(f) if len(r) == len(FRAME_COLUMNS))
        self._file.flush()
        shutil.rmtree(folder, ignore_errors=True)

    def order(self, units: list[str]) -> None:
        """Rewrite frames.csv with its units in ``units``' order (the order of a run in
        one process), each unit's rows as they were."""
        self._file.close()
        header, body = read_rows(self.out)
        i_tracker, i_phase, i_config = (header.index(c) for c in ("tracker", "phase", "config"))
        rank = {u: i for i, u in enumerate(units)}
        body.sort(key=lambda r: rank.get(
            _unit_of(self.metadata, r[i_tracker], r[i_phase], r[i_config]), len(rank)))  # fmt: skip
        with replacing_file(self.out / "frames.csv", self.out, durable=True, newline="") as f:
            w = csv.writer(f)
            w.writerow(header)
            w.writerows(body)
        self._file = open_append(self.out / "frames.csv", self.out)
        self._csv = csv.writer(self._file)

    def close(self, status: str, **extra: object) -> None:
        sync(self._file)
        self._file.close()
        self.metadata.update(status=status, end=now(), **extra)
        self._write_meta()


#: A worker's unit in progress: ``parts/<unit>.csv`` (its rows) and ``.json`` (when done).
PARTS = "parts"


def part_paths(out: Path, key: str) -> tuple[Path, Path]:
    name = key.replace("/", "__")
    return Path(out) / PARTS / f"{name}.csv", Path(out) / PARTS / f"{name}.json"


def frame_row(values: dict) -> list:
    """A frames.csv row of a record's values."""
    return [_fmt(values.get(c, "")) for c in FRAME_COLUMNS]


def save_programmed_path(out: Path, name: str, points: np.ndarray) -> None:
    """The programmed tooltip path of one tracker's dynamic phase (CSV, m)."""
    path = Path(out) / "trajectories" / f"{name}_dynamic_programmed.csv"
    with replacing(path, out) as tmp:
        np.savetxt(tmp, points, delimiter=",", header="x,y,z", comments="", fmt="%.9f")


class PartWriter:
    """One unit's rows, written by a worker process into ``parts/`` of the run folder
    (opened anew: a unit run again leaves one copy); the run's RunWriter takes the
    part in when the unit has finished."""

    def __init__(self, out: Path, key: str) -> None:
        self.out, self.protocol_s, self.warnings = Path(out), 0.0, []
        self.csv_path, self.json_path = part_paths(out, key)
        self.csv_path.parent.mkdir(exist_ok=True)
        self.json_path.unlink(missing_ok=True)
        self.csv_path.unlink(missing_ok=True)
        self._file = open_append(self.csv_path, self.out)
        self._csv = csv.writer(self._file)

    def row(self, values: dict) -> None:
        self._csv.writerow(frame_row(values))

    def save_path(self, name: str, points: np.ndarray) -> None:
        save_programmed_path(self.out, name, points)

    def warn(self, text: str) -> None:
        """Kept for the run's process to print."""
        self.warnings.append(text)

    def __enter__(self) -> PartWriter:
        return self

    def __exit__(self, kind: type | None, *exc: object) -> None:
        self._file.close()
        if kind is None:  # the unit finished: its seconds say so
            summary = {"protocol_s": self.protocol_s, "warnings": self.warnings}
            write_text(self.json_path, json.dumps(summary), self.out)


_UNIT_COLUMNS = tuple(FRAME_COLUMNS.index(c) for c in ("tracker", "phase", "config"))


def _whole(meta: dict, unit: str, rows: int) -> bool:
    """Whether a unit recorded as done still has every row it was recorded with (a
    folder written before the counts were kept: any row)."""
    expected = meta.get("unit_rows", {}).get(unit)
    if expected is None:
        return rows > 0
    if rows != expected:
        print(f"--resume: unit {unit} has {rows} of its {expected} rows on disk; it runs "
              "again", file=sys.stderr)  # fmt: skip
    return rows == expected


def _unit_of(meta: dict, tracker: str, phase: str, config: str) -> str:
    """The unit key of a row: trackers sharing frames are grouped as in the runner."""
    group = meta.get("groups", {}).get(tracker, tracker)
    return f"{group}/{phase}" if phase == "dynamic" else f"{group}/{phase}/{config}"


def _fmt(v: object) -> object:
    if isinstance(v, float | np.floating):
        return "" if not np.isfinite(v) else f"{float(v):.9g}"
    if isinstance(v, bool | np.bool_):
        return int(v)
    return v


class RunFolderError(TwinError, ValueError):
    """A run folder whose run.json or frames.csv cannot be read; the message says where."""


TEXT_COLUMNS = ("tracker", "phase", "config", "stream", "reason")


def read_meta(run_dir: Path) -> dict:
    """``run.json`` of a run folder; RunFolderError when it is missing or not a run's."""
    path = Path(run_dir) / "run.json"
    if not Path(run_dir).is_dir():
        raise RunFolderError(f"{run_dir} is not a run folder: expected a folder of `twin bench`")
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RunFolderError(f"{run_dir}: no run.json, not a run folder") from None
    except (OSError, ValueError) as e:
        raise RunFolderError(f"{path}: not readable JSON ({e})") from None
    if not isinstance(meta, dict):
        raise RunFolderError(f"{path}: expected a JSON object, found {type(meta).__name__}")
    missing = [k for k in ("scenario", "seed", "trackers") if k not in meta]
    if missing or not isinstance(meta.get("trackers"), dict):
        raise RunFolderError(f"{path}: missing {', '.join(missing) or 'the trackers table'}")
    return meta


@dataclass(frozen=True)
class TrackerEntry:
    """One tracker of a run, as run.json's ``trackers`` table records it."""

    tool: str
    fps: float
    emitter: bool | None
    settings: dict
    filter: dict | None = None  # its poses' filter (twin.bench_scenario.PoseFilter's keys)


@dataclass(frozen=True)
class RunInfo:
    """``run.json``, read and checked (:func:`read_run`): what a run ran and how it
    went.  RunWriter writes the file; every reader of it takes this.  Times in s."""

    scenario: str
    seed: int
    trackers: dict[str, TrackerEntry]
    description: str = ""
    backend: str = "sim"
    backend_info: dict = field(default_factory=dict)
    status: str = "?"
    start: str = "?"
    git: str = "?"
    protocol_s: float = 0.0
    wall_s: float = 0.0
    real_time_factor: float | None = None
    reference: str | None = None
    realism: dict | None = None
    gt: dict = field(default_factory=dict)
    intrinsics: dict = field(default_factory=dict)
    groups: dict = field(default_factory=dict)
    completed_units: tuple[str, ...] = ()
    unit_rows: dict = field(default_factory=dict)
    score: dict | None = None
    scenario_file: str | None = None
    scenario_sha256: str | None = None
    camera: str = "d435i"  # the camera's registry name (runs before cameras: the D435i)
    #: the file as read, for a writer that copies it (twin score's scored run)
    raw: dict = field(default_factory=dict, repr=False, compare=False)


#: run.json's keys and the JSON types each may have (None: may be null)
_RUN_TYPES: dict[str, tuple] = {
    "scenario": (str,), "seed": (int,), "description": (str,), "backend": (str,),
    "backend_info": (dict, None), "status": (str,), "start": (str,), "git": (str, None),
    "protocol_s": (int, float), "wall_s": (int, float), "real_time_factor": (int, float, None),
    "reference": (str, None), "realism": (dict, None), "gt": (dict,), "intrinsics": (dict,),
    "groups": (dict,), "completed_units": (list,), "unit_rows": (dict,), "score": (dict, None),
    "scenario_file": (str,), "scenario_sha256": (str, None), "camera": (str,),
}  # fmt: skip


_JSON_KIND = {str: "text", int: "an integer", float: "a number", bool: "true or false",
              dict: "a table", list: "a list"}  # fmt: skip


def _check_gt(gt: dict, path: Path) -> None:
    """run.json's GT table: the scan SDs s (3, m), u_ref (m), k ('2' or 't'), n."""
    s = gt.get("s", [0.0, 0.0, 0.0])
    if not (isinstance(s, list) and len(s) == 3
            and all(type(x) in (int, float) and x >= 0 for x in s)):  # fmt: skip
        raise RunFolderError(f"{path}: gt.s: expected three scan SDs >= 0 (m)")
    u_ref = gt.get("u_ref", 0.0)
    if type(u_ref) not in (int, float) or not u_ref >= 0:
        raise RunFolderError(f"{path}: gt.u_ref: expected a number >= 0 (m)")
    if gt.get("k", "2") not in ("2", "t"):
        raise RunFolderError(f"{path}: gt.k = {gt['k']!r}: expected '2' or 't'")
    n = gt.get("n")
    if n is not None and (type(n) is not int or n < 0):
        raise RunFolderError(f"{path}: gt.n: expected an integer >= 0, or null")


def read_run(run_dir: Path) -> RunInfo:
    """``run.json`` of a run folder as a RunInfo; RunFolderError names the key whose
    value has the wrong type, or what is missing."""
    meta = read_meta(run_dir)
    path = Path(run_dir) / "run.json"
    values = {}
    for key, kinds in _RUN_TYPES.items():
        if key not in meta:
            continue
        v = meta[key]
        ok = (v is None and None in kinds) or (
            type(v) in tuple(k for k in kinds if k is not None) and not isinstance(v, bool)
        )
        if not ok:
            wanted = "a number" if float in kinds else _JSON_KIND[kinds[0]]
            found = _JSON_KIND.get(type(v), "null")
            raise RunFolderError(f"{path}: {key} is {found}, expected {wanted}")
        values[key] = v
    from twin.tools import tool_names

    trackers = {}
    for name, e in meta["trackers"].items():
        if not isinstance(e, dict) or not isinstance(e.get("tool"), str):
            raise RunFolderError(f"{path}: trackers.{name} has no tool")
        if e["tool"] not in tool_names():
            raise RunFolderError(f"{path}: trackers.{name}.tool = {e['tool']!r} is not a known "
                                 f"tool (expected one of {', '.join(tool_names())})")  # fmt: skip
        trackers[name] = TrackerEntry(e["tool"], e.get("fps", 0.0), e.get("emitter"),
                                      e.get("settings") or {}, e.get("filter"))  # fmt: skip
    _check_gt(values.get("gt", {}), path)
    values["completed_units"] = tuple(values.get("completed_units", ()))
    values["backend_info"] = values.get("backend_info") or {}
    values["git"] = values.get("git") or "?"
    return RunInfo(trackers=trackers, raw=meta, **values)


def read_rows(run_dir: Path) -> tuple[list[str], list[list[str]]]:
    """The header and rows of ``frames.csv``; RunFolderError for a file that is missing,
    empty, not UTF-8 or lacking columns.  Rows are as written (a cut one included)."""
    path = Path(run_dir) / "frames.csv"
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except FileNotFoundError:
        raise RunFolderError(f"{run_dir}: no frames.csv, not a run folder") from None
    except UnicodeDecodeError as e:
        raise RunFolderError(f"{path}: not UTF-8 text (byte at {e.start})") from None
    if not rows:
        raise RunFolderError(f"{path}: frames.csv is empty (the run recorded nothing)")
    missing = [c for c in FRAME_COLUMNS if c not in rows[0]]
    if missing:
        raise RunFolderError(f"{path}: the header lacks {', '.join(missing[:3])}")
    return rows[0], rows[1:]


def read_frames(run_dir: Path) -> dict[str, np.ndarray]:
    """``frames.csv`` as columns: strings for the labels, floats (NaN for empty) for the
    rest; RunFolderError names the line of a cut row or a cell that is not a number."""
    header, rows = read_rows(run_dir)
    path = Path(run_dir) / "frames.csv"
    if not rows:
        raise RunFolderError(f"{path}: frames.csv has no frames (only its header)")
    index = {c: header.index(c) for c in FRAME_COLUMNS}
    values: dict[str, list] = {c: [] for c in FRAME_COLUMNS}
    for line, row in enumerate(rows, start=2):
        if len(row) != len(header):
            raise RunFolderError(
                f"{path} line {line}: cut short ({len(row)} of {len(header)} fields, an "
                "interrupted write); `twin bench --resume` drops it"
            )
        for c, i in index.items():
            x = row[i]
            if c in TEXT_COLUMNS:
                values[c].append(x)
                continue
            try:
                values[c].append(float(x) if x != "" else np.nan)
            except ValueError:
                raise RunFolderError(f"{path} line {line}: column {c!r} is not a number") from None
    return {
        c: np.array(v, dtype=object) if c in TEXT_COLUMNS else np.array(v, float)
        for c, v in values.items()
    }


def write_tum(path: Path, t: np.ndarray, poses: np.ndarray, root: Path | None = None) -> int:
    """TUM trajectory (``timestamp tx ty tz qx qy qz qw``) of the finite poses; the count."""
    ok = np.isfinite(poses[:, 0, 0])
    t, poses = np.asarray(t)[ok], poses[ok]
    quats = quat_from_matrix(poses[:, :3, :3]) if len(poses) else np.zeros((0, 4))
    rows = []
    for ti, T, (w, x, y, z) in zip(t, poses, quats, strict=True):
        rows.append(
            f"{ti:.6f} " + " ".join(f"{v:.9f}" for v in (T[0, 3], T[1, 3], T[2, 3], x, y, z, w))
        )
    write_text(path, "\n".join(rows) + ("\n" if rows else ""), root)
    return len(rows)


def make_out_dir(path: str | Path, force: bool, inputs: Iterable[str | Path] = ()) -> Path:
    """The output folder of a new run, made and locked for this process: UsageError for
    a file, a non-empty folder without ``force``, one of the command's ``inputs`` or a
    folder holding one, a folder another process writes, or a place that is not
    writable (nothing is written then)."""
    out = Path(path)
    not_an_input(out, inputs)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out} is a file: expected a folder")
    if _holds_files(out) and not force:
        raise UsageError(
            f"--out {out} exists and is not empty: choose a new folder or pass --force"
        )
    parent = out.parent if not out.exists() else out
    while not parent.exists():
        parent = parent.parent
    if not os.access(parent, os.W_OK):
        raise UsageError(f"--out {out}: {parent} is not writable")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UsageError(f"--out {out}: not writable ({e.strerror})") from None
    lock_folder(out)
    # again, now that it is ours: a run started at the same instant may have written
    if _holds_files(out) and not force:
        raise UsageError(
            f"--out {out} exists and is not empty: choose a new folder or pass --force"
        )
    return out


def _holds_files(folder: Path) -> bool:
    """Whether ``folder`` exists and holds anything but its lock file."""
    return folder.is_dir() and any(p.name != LOCK for p in folder.iterdir())
