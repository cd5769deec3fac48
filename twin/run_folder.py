"""A run folder's format and its readers: ``run.json`` (metadata), ``frames.csv``
(one row per tracker and frame), ``trajectories/`` (TUM files and the programmed
paths).  SI units; quaternions (w, x, y, z) in the CSV, converted to TUM's
(x, y, z, w) on write.  ``twin/run_writer.py`` writes it; every reader takes
`read_run` and `read_frames`.
"""

from __future__ import annotations

import csv
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from twin.config import json_document
from twin.errors import TwinError
from twin.transforms import matrix_from_quat, quat_from_matrix

#: Markers with their own columns in frames.csv (p0..p3, uv0..uv3, gt_uv0..gt_uv3).
N_MARKERS = 4
POSE = ("qw", "qx", "qy", "qz", "x", "y", "z")
GT_POSE = tuple(f"gt_{c}" for c in POSE)
#: The run's record: what ran, how it went and the units it completed.
RUN_JSON = "run.json"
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


class RunFolderError(TwinError, ValueError):
    """A run folder whose run.json or frames.csv cannot be read; the message says where."""


TEXT_COLUMNS = ("tracker", "phase", "config", "stream", "reason")


def read_meta(run_dir: Path) -> dict:
    """``run.json`` of a run folder; RunFolderError when it is missing or not a run's."""
    path = Path(run_dir) / RUN_JSON
    if not Path(run_dir).is_dir():
        raise RunFolderError(f"{run_dir} is not a run folder: expected a folder of `twin bench`")
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise RunFolderError(f"{run_dir}: no run.json, not a run folder") from None
    except (OSError, ValueError) as e:
        raise RunFolderError(f"{path}: not readable JSON ({e})") from None
    meta = json_document(text, str(path), RunFolderError)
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
    #: the tool's tooltip (3,) and markers (N, 3) in T, m, as the run recorded them
    #: (None in a run folder from before they were)
    tip: np.ndarray | None = None
    markers: np.ndarray | None = None


@dataclass(frozen=True)
class RunInfo:
    """``run.json``, read and checked (`read_run`): what a run ran and how it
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
    camera_device: str | None = None  # its full name (None: a camera no longer registered)
    #: the physically based renderer's settings and build (None: MuJoCo's frames)
    render: dict | None = None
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
    "camera_device": (str, None), "render": (dict, None),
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
    path = Path(run_dir) / RUN_JSON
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
    if values.get("camera_device") is None:  # a run from before it was recorded
        from twin.camera_spec import device_of

        values["camera_device"] = device_of(values.get("camera", RunInfo.camera))
    from twin.tools import is_tool, known_tools

    trackers = {}
    for name, e in meta["trackers"].items():
        if not isinstance(e, dict) or not isinstance(e.get("tool"), str):
            raise RunFolderError(f"{path}: trackers.{name} has no tool")
        tip, markers = _tool_model(e.get("tool_model"), f"{path}: trackers.{name}.tool_model")
        if tip is None and not is_tool(e["tool"]):
            raise RunFolderError(f"{path}: trackers.{name}.tool = {e['tool']!r} is not a known "
                                 f"tool (expected one of {known_tools()})")  # fmt: skip
        trackers[name] = TrackerEntry(e["tool"], e.get("fps", 0.0), e.get("emitter"),
                                      e.get("settings") or {}, e.get("filter"),
                                      tip, markers)  # fmt: skip
    _check_gt(values.get("gt", {}), path)
    values["completed_units"] = tuple(values.get("completed_units", ()))
    values["backend_info"] = values.get("backend_info") or {}
    values["git"] = values.get("git") or "?"
    return RunInfo(trackers=trackers, raw=meta, **values)


def _tool_model(value: object, where: str) -> tuple[np.ndarray | None, np.ndarray | None]:
    """A run.json tracker's ``tool_model`` (its tooltip and markers in T, m), checked;
    (None, None) where the run did not record one."""
    if value is None:
        return None, None
    try:
        tip = np.asarray(value["tip"], float)
        markers = np.asarray(value["markers"], float)
        if markers.size == 0:
            markers = markers.reshape(0, 3)
    except (KeyError, TypeError, ValueError):
        raise RunFolderError(f"{where}: expected a tip (3 numbers) and markers (rows of 3 "
                             "numbers), m") from None  # fmt: skip
    if tip.shape != (3,) or markers.ndim != 2 or markers.shape[1] != 3:
        raise RunFolderError(f"{where}: expected a tip of 3 numbers and markers of rows of 3, "
                             f"got {tip.shape} and {markers.shape}")  # fmt: skip
    if not (np.isfinite(tip).all() and np.isfinite(markers).all()):
        raise RunFolderError(f"{where}: not finite")
    return tip, markers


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


#: frames.csv's columns that name a row's unit (its tracker's group, phase, configuration).
UNIT_COLUMNS = tuple(FRAME_COLUMNS.index(c) for c in ("tracker", "phase", "config"))


def unit_of(meta: dict, tracker: str, phase: str, config: str) -> str:
    """The unit key of a row: trackers sharing frames are grouped as in the runner."""
    group = meta.get("groups", {}).get(tracker, tracker)
    return f"{group}/{phase}" if phase == "dynamic" else f"{group}/{phase}/{config}"


def unit_rank(meta: dict) -> Callable[[str], int]:
    """A unit's place in the protocol (run.json's ``units``; an unknown unit last)."""
    rank = {u: i for i, u in enumerate(meta.get("units", []))}
    return lambda unit: rank.get(unit, len(rank))


def in_protocol_order(meta: dict) -> bool:
    """Whether a run's completed units are in the protocol's order (the order of a run
    in one process; a run folder that names no order is taken as in it)."""
    done = meta.get("completed_units", [])
    return not meta.get("units") or done == sorted(done, key=unit_rank(meta))


def protocol_order(meta: dict, header: list[str], body: list[list[str]]) -> list[list[str]]:
    """``body``'s rows with their units in the protocol's order, each unit's rows as
    they were."""
    rank, (i, j, k) = unit_rank(meta), (header.index(c) for c in ("tracker", "phase", "config"))
    return sorted(body, key=lambda r: rank(unit_of(meta, r[i], r[j], r[k])))


def check_recorded(meta: RunInfo, cols: dict[str, np.ndarray], where: Path) -> None:
    """RunFolderError when a complete run's frames.csv lacks rows its run.json says
    each unit recorded (a file cut or edited after the run): a report of what is
    left would be a report of another run."""
    if meta.status != "complete" or not meta.unit_rows:
        return
    raw = meta.raw
    found: dict[str, int] = {}
    for t, p, c in zip(cols["tracker"], cols["phase"], cols["config"], strict=True):
        key = unit_of(raw, t, p, c)
        found[key] = found.get(key, 0) + 1
    short = [(u, found.get(u, 0), n) for u, n in meta.unit_rows.items() if found.get(u, 0) != n]
    if short:
        unit, have, recorded = short[0]
        total = sum(meta.unit_rows.values())
        raise RunFolderError(
            f"{Path(where) / 'frames.csv'}: {sum(found.values())} rows where the complete run "
            f"recorded {total} ({unit}: {have} of {recorded}, and {len(short) - 1} units more): "
            "it changed after the run; run the scenario again"
        )


def programmed_path_file(run_dir: Path, tracker: str) -> Path:
    """Where a tracker's programmed tooltip path of the dynamic phase is kept."""
    return Path(run_dir) / "trajectories" / f"{tracker}_dynamic_programmed.csv"


def read_programmed_path(run_dir: Path, tracker: str) -> np.ndarray:
    """A tracker's programmed tooltip path (N, 3, m, lens frame), empty when the run has
    none; RunFolderError names the file when it is not N rows of x,y,z."""
    path = programmed_path_file(run_dir, tracker)
    if not path.exists():
        return np.zeros((0, 3))
    try:
        points = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except ValueError:
        raise RunFolderError(f"{path}: expected rows of three numbers x,y,z (m)") from None
    if points.size and (points.shape[1] != 3 or not np.isfinite(points).all()):
        raise RunFolderError(f"{path}: expected rows of three finite numbers x,y,z (m)")
    return points.reshape(-1, 3)
