"""Readers of the pose logs external trackers write, each to times (N,) in
seconds and poses (N, 4, 4) of the tool in metres, right-handed; NaN poses
for the frames the tracker logged as lost.  Each format's frame and units:

- ``csv``: this project's log (``twin/trackers/pose_log.py``): ``t`` and ``qw..z,x,y,z``
  or ``m00..m33``, metres, in a lens frame L (OpenCV: x right, y down, z forward).
- ``tum``: ``timestamp tx ty tz qx qy qz qw`` (evo, TUM RGB-D), metres.
- ``unity``: a Vuforia/Unity log, ``time,pos_x,pos_y,pos_z,rot_x,rot_y,rot_z,rot_w``:
  the target in the ARCamera's frame, Unity's left-handed axes (x right, y up,
  z forward), metres; mirrored in y to OpenCV's lens frame.
- ``mrtk``: HoloLens research mode / MRTK pose CSV,
  ``Timestamp,PositionX..Z,RotationX..W``: the timestamp in 100 ns ticks, Unity's
  left-handed world, metres (a world frame: score it with ``--align``).
- ``ndi``: NDI Polaris/Aurora tool transforms, millimetres, the tracker's frame,
  in either of two layouts: a table ``Frame,State,Q0,Qx,Qy,Qz,Tx,Ty,Tz`` (and
  ``Time`` in s if logged), ``State`` other than ``OK`` a lost frame; or the CSV
  NDI's Combined API sample writes (first cell ``#Tools``: per row the tool count,
  then per tool ``ToolInfo,Frame#,PortHandle,Face#,TransformStatus,Q0..Tz,Error``
  and its markers, ``Missing`` for a lost frame). A log without ``Time`` counts
  ``Frame`` at the tracker's rate, which the log does not say: it needs ``rate_hz``.
- ``motive``: OptiTrack Motive's CSV export (its 7 header rows, then ``Frame,
  Time (Seconds)`` and one rigid body's quaternion X,Y,Z,W and position X,Y,Z),
  metres, Motive's y-up world (score it with ``--align``).
"""

from __future__ import annotations

import csv
from collections.abc import Callable
from pathlib import Path

import numpy as np

from twin.errors import TwinError
from twin.limits import MAX_LOG_BYTES
from twin.trackers.pose_log import (
    QUATERNION_TOLERANCE,
    is_number,
    read_pose_log,
    shown_columns,
)
from twin.transforms import make_T, matrix_from_quat

#: Unity's left-handed axes (y up) to OpenCV's (y down): a mirror in y.
MIRROR_Y = np.diag([1.0, -1.0, 1.0])
#: The first cell of the CSV NDI's Combined API sample writes (``writeCSV``).
NDI_SAMPLE_FIRST_CELL = "#Tools"


class PoseFormatError(TwinError, ValueError):
    """A pose log that is not of its format; the message names the file and line."""


def _rows(path: Path, delimiter: str = ",") -> list[list[str]]:
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            return [r for r in csv.reader(f, delimiter=delimiter) if any(c.strip() for c in r)]
    except FileNotFoundError:
        raise PoseFormatError(f"pose log {path}: no such file") from None
    except UnicodeDecodeError as e:
        raise PoseFormatError(f"pose log {path}: not UTF-8 text (byte at {e.start})") from None


def _listed(names: list[str]) -> str:
    """Names read from a log, for a message to pick one: control characters escaped
    (one line, nothing for the terminal to run) and each cut at 40 characters."""
    shown = [n if n.isprintable() else n.encode("unicode_escape").decode() for n in names]
    return ", ".join(n if len(n) <= 40 else n[:39] + "…" for n in shown)


def _pose(q_wxyz: np.ndarray, p: np.ndarray, where: str) -> np.ndarray:
    if not (np.isfinite(q_wxyz).all() and np.isfinite(p).all()):
        raise PoseFormatError(f"{where}: the pose is not finite")
    norm = float(np.linalg.norm(q_wxyz))
    if abs(norm - 1.0) > QUATERNION_TOLERANCE:
        raise PoseFormatError(f"{where}: |q| = {norm:.6g}: expected a unit quaternion")
    return make_T(matrix_from_quat(q_wxyz / norm), p)


def _columns(
    path: Path, rows: list[list[str]], header: list[str], names: tuple[str, ...], first: int
) -> tuple[list[int], list[tuple[int, list[str]]]]:
    missing = [n for n in names if n not in header]
    if missing:
        raise PoseFormatError(
            f"pose log {path}: no column {', '.join(missing)} (has: {shown_columns(header)})"
        )
    return [header.index(n) for n in names], [(first + i, r) for i, r in enumerate(rows)]


def _numbers(row: list[str], cols: list[int], where: str) -> np.ndarray | None:
    """The row's values at ``cols``; None when they are all empty (a logged loss)."""
    cells = [row[c].strip() if c < len(row) else "" for c in cols]
    if all(c == "" for c in cells):
        return None
    try:
        return np.array([float(c) for c in cells])
    except ValueError:  # named by its field; what the cell holds is not echoed
        field = next(c for c, x in zip(cols, cells, strict=True) if not is_number(x, False))
        raise PoseFormatError(f"{where}: field {field + 1} is not a number") from None


def _finish(path: Path, t: list[float], T: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    if not t:
        raise PoseFormatError(f"pose log {path} has no rows")
    times, poses = np.array(t), np.array(T)
    if not np.isfinite(times).all():
        raise PoseFormatError(f"pose log {path}: a time is not finite")
    order = np.argsort(times, kind="stable")
    times, poses = times[order], poses[order]
    same = np.flatnonzero(np.diff(times) == 0)
    if len(same):
        differ = [i for i in same if not np.array_equal(poses[i], poses[i + 1])]
        if differ:
            i = differ[0]
            first, second = sorted((int(order[i]) + 1, int(order[i + 1]) + 1))
            raise PoseFormatError(
                f"pose log {path}: {len(differ)} times hold two different poses (the first "
                f"t = {times[i]!r}: poses {first} and {second} of the file); a log gives one "
                "pose per time"
            )
        keep = np.concatenate([[True], np.diff(times) > 0])  # the same pose twice: once
        times, poses = times[keep], poses[keep]
    return times, poses


def read_csv(path: Path) -> tuple[np.ndarray, np.ndarray]:
    try:
        return read_pose_log(path)
    except ValueError as e:
        raise PoseFormatError(str(e)) from None


def read_tum(path: Path) -> tuple[np.ndarray, np.ndarray]:
    t, T = [], []
    with open(path, encoding="utf-8") as f:
        for line_no, line in enumerate(f, start=1):
            if not line.strip() or line.lstrip().startswith("#"):
                continue
            where = f"pose log {path} line {line_no}"
            parts = line.split()
            if len(parts) != 8:
                raise PoseFormatError(f"{where}: {len(parts)} values, expected 8 (TUM)")
            try:
                v = np.array([float(x) for x in parts])
            except ValueError:
                raise PoseFormatError(f"{where}: not a number in {parts}") from None
            t.append(v[0])
            T.append(_pose(v[[7, 4, 5, 6]], v[1:4], where))
    return _finish(path, t, T)


def _unity_like(
    path: Path, names: tuple[str, ...], time_scale: float
) -> tuple[np.ndarray, np.ndarray]:
    rows = _rows(path)
    if not rows:
        raise PoseFormatError(f"pose log {path} has no rows")
    cols, body = _columns(path, rows[1:], [h.strip() for h in rows[0]], names, 2)
    t, T = [], []
    for line_no, row in body:
        where = f"pose log {path} line {line_no}"
        time = _numbers(row, cols[:1], where)
        if time is None:
            raise PoseFormatError(f"{where}: no time")
        v = _numbers(row, cols[1:], where)
        t.append(time[0] * time_scale)
        if v is None:
            T.append(np.full((4, 4), np.nan))
            continue
        pose = _pose(v[[6, 3, 4, 5]], v[:3], where)  # Unity: x, y, z, w
        T.append(make_T(MIRROR_Y @ pose[:3, :3] @ MIRROR_Y, MIRROR_Y @ pose[:3, 3]))
    return _finish(path, t, T)


def read_unity(path: Path) -> tuple[np.ndarray, np.ndarray]:
    names = ("time", "pos_x", "pos_y", "pos_z", "rot_x", "rot_y", "rot_z", "rot_w")
    return _unity_like(path, names, 1.0)


def read_mrtk(path: Path) -> tuple[np.ndarray, np.ndarray]:
    names = ("Timestamp", "PositionX", "PositionY", "PositionZ",
             "RotationX", "RotationY", "RotationZ", "RotationW")  # fmt: skip
    return _unity_like(path, names, 1e-7)


def _counter(path: Path, frames: list[float], rate_hz: float | None) -> list[float]:
    """Frame numbers as seconds at ``rate_hz``; refused without it (a rate guessed
    would scale every speed and every clock offset)."""
    if rate_hz is None:
        raise PoseFormatError(
            f"pose log {path} stamps its rows by frame number only: give the tracker's "
            "frame rate with --rate HZ (e.g. 60 for a Polaris Vega, 20 for a Vicra)"
        )
    return [f / rate_hz for f in frames]


def read_ndi(
    path: Path, body: str | None = None, rate_hz: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """An NDI log in either layout (module docstring); ``body`` a tool's ToolInfo or
    port handle in the Combined API sample's layout; ``rate_hz`` the frame rate of a
    log without a ``Time`` column."""
    rows = _rows(path)
    if not rows:
        raise PoseFormatError(f"pose log {path} has no rows")
    if rows[0][0].strip() == NDI_SAMPLE_FIRST_CELL:
        return _read_ndi_sample(path, rows, body, rate_hz)
    if body is not None:
        raise PoseFormatError(f"--body {body!r}: {path} is an NDI table of one tool")
    header = [h.strip() for h in rows[0]]
    names = ("Frame", "State", "Q0", "Qx", "Qy", "Qz", "Tx", "Ty", "Tz")
    cols, lines = _columns(path, rows[1:], header, names, 2)
    time_col = header.index("Time") if "Time" in header else None
    frames, stamps, T = [], [], []
    for line_no, row in lines:
        where = f"pose log {path} line {line_no}"
        frame = _numbers(row, cols[:1], where)
        if frame is None:
            raise PoseFormatError(f"{where}: no frame number")
        frames.append(frame[0])
        if time_col is not None:
            stamp = _numbers(row, [time_col], where)
            if stamp is None:
                raise PoseFormatError(f"{where}: no time")
            stamps.append(stamp[0])
        state = row[cols[1]].strip() if cols[1] < len(row) else ""
        v = _numbers(row, cols[2:], where) if state == "OK" else None
        T.append(np.full((4, 4), np.nan) if v is None else _pose(v[:4], v[4:] * 1e-3, where))
    if time_col is None:
        return _finish(path, _counter(path, frames, rate_hz), T)
    return _finish(path, [s / rate_hz for s in stamps] if rate_hz else stamps, T)


def _read_ndi_sample(
    path: Path, rows: list[list[str]], body: str | None, rate_hz: float | None
) -> tuple[np.ndarray, np.ndarray]:
    """The Combined API sample's CSV: one header row, then per row the tool count and
    each tool's fields; a lost transform is ``Missing`` and one field shorter in some
    versions of the sample, so each tool is read by walking its fields."""
    frames, T, tools, pick = [], [], None, 0
    for line_no, row in enumerate(rows[1:], start=2):
        where = f"pose log {path} line {line_no}"
        parsed = _ndi_sample_tools([c.strip() for c in row], where)
        names = [(info, port) for info, port, _, _ in parsed]
        if tools is None:
            tools = names
            listed = _listed([info or port for info, port in tools])
            if body is None and len(tools) > 1:
                raise PoseFormatError(f"pose log {path} holds {len(tools)} tools "
                                      f"({listed}): pick one with --body NAME (its "
                                      "ToolInfo or port)")  # fmt: skip
            if body is not None:
                pick = next((k for k, n in enumerate(tools) if body in n), None)
                if pick is None:
                    raise PoseFormatError(f"--body {body!r}: {path} holds {listed}")
        elif names != tools:
            raise PoseFormatError(f"{where}: not the tools of line 2 (a tool was added or "
                                  "removed during the log)")  # fmt: skip
        frame, v = parsed[pick][2:]
        frames.append(frame)
        T.append(np.full((4, 4), np.nan) if v is None else _pose(v[:4], v[4:7] * 1e-3, where))
    if tools is None:
        raise PoseFormatError(f"pose log {path} has no rows")
    return _finish(path, _counter(path, frames, rate_hz), T)


def _ndi_sample_tools(
    cells: list[str], where: str
) -> list[tuple[str, str, float, np.ndarray | None]]:
    """Each tool of one row of the Combined API sample's CSV: its ``ToolInfo``, its
    port handle, its frame number, and ``q0..qz, tx..tz`` (mm), None when
    ``Missing``."""

    def field(i: int) -> str:
        if i >= len(cells):
            raise PoseFormatError(f"{where}: the row ends at field {len(cells)}, "
                                  f"expected more of an NDI tool (field {i + 1})")  # fmt: skip
        return cells[i]

    def number(i: int) -> float:
        if not is_number(field(i), False):
            raise PoseFormatError(f"{where}: field {i + 1} is not a number")
        return float(cells[i])

    count, i, tools = number(0), 1, []
    if count != int(count) or not 1 <= count <= 64:
        raise PoseFormatError(f"{where}: field 1 (#Tools) is {count:g}: expected 1 to 64 tools")
    for _ in range(int(count)):
        info, frame, port = field(i), number(i + 1), field(i + 2)
        i += 3
        if field(i) == "Missing" or field(i + 1) == "Missing":
            i += 9 if field(i) == "Missing" else 10  # Missing and 8 empty fields
            v = None
        else:
            v = np.array([number(k) for k in range(i + 2, i + 9)])  # after Face#, status
            i += 10  # Face#, TransformStatus, Q0..Qz, Tx..Tz, Error
        markers = number(i)
        if markers != int(markers) or markers < 0:
            raise PoseFormatError(f"{where}: field {i + 1} (#Markers) is {markers:g}")
        i += 1 + 4 * int(markers)  # each marker: status, x, y, z
        tools.append((info, port, frame, v))
    if i < len(cells) and any(cells[i:]):
        raise PoseFormatError(f"{where}: {len(cells) - i} fields after the last of "
                              f"{int(count)} tools")  # fmt: skip
    return tools


def read_motive(path: Path, body: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A Motive CSV export: the rigid body ``body`` (the only one when None; several
    are refused, naming them), quaternions only, metres or millimetres."""
    rows = _rows(path)
    header_at = next((i for i, r in enumerate(rows) if r[:1] == ["Frame"]), None)
    if header_at is None or header_at < 2 or len(rows[header_at]) < 9:
        raise PoseFormatError(
            f"pose log {path}: not a Motive CSV export "
            "(no 'Frame,Time (Seconds),X,Y,Z,W,X,Y,Z' row)"
        )
    settings = dict(zip(rows[0][::2], rows[0][1::2], strict=False))
    if settings.get("Rotation Type", "Quaternion") != "Quaternion":
        raise PoseFormatError(f"pose log {path}: rotations as {settings['Rotation Type']}; "
                              "export them as quaternions (Motive: Rotation Type)")  # fmt: skip
    kinds = rows[header_at - 1]  # "Rotation" x4, "Position" x3 per rigid body
    width = len(rows[header_at])
    if header_at >= 4:  # the Type and Name rows above the ID row
        types = (rows[header_at - 4] + [""] * width)[:width]
        names = (rows[header_at - 3] + [""] * width)[:width]
    else:
        types, names = ["Rigid Body"] * width, ["(unnamed)"] * width
    bodies = list(dict.fromkeys(n for n, k in zip(names, types, strict=True) if k == "Rigid Body"))
    if body is None and len(bodies) > 1:
        raise PoseFormatError(f"pose log {path} holds {len(bodies)} rigid bodies "
                              f"({_listed(bodies)}): pick one with --body NAME")  # fmt: skip
    if body is not None and body not in bodies:
        raise PoseFormatError(f"--body {body!r}: {path} holds "
                              f"{_listed(bodies) or 'no rigid body'}")  # fmt: skip
    chosen = body if body is not None else (bodies[0] if bodies else None)

    def columns(kind: str) -> list[int]:
        return [i for i, k in enumerate(kinds[:width]) if k == kind and (
            chosen is None or (types[i] == "Rigid Body" and names[i] == chosen))]  # fmt: skip

    rot, pos = columns("Rotation")[:4], columns("Position")[:3]
    if len(rot) != 4 or len(pos) != 3:
        raise PoseFormatError(f"pose log {path}: expected one rigid body's quaternion and position")
    scale = 1e-3 if "Millimeters" in ",".join(rows[0]) else 1.0
    t, T = [], []
    for i, row in enumerate(rows[header_at + 1 :], start=header_at + 2):
        where = f"pose log {path} line {i}"
        time = _numbers(row, [1], where)
        if time is None:
            raise PoseFormatError(f"{where}: no time")
        q = _numbers(row, rot, where)
        p = _numbers(row, pos, where)
        t.append(time[0])
        lost = q is None or p is None
        T.append(np.full((4, 4), np.nan) if lost else _pose(q[[3, 0, 1, 2]], p * scale, where))
    return _finish(path, t, T)


READERS: dict[str, Callable[[Path], tuple[np.ndarray, np.ndarray]]] = {
    "csv": read_csv,
    "tum": read_tum,
    "unity": read_unity,
    "mrtk": read_mrtk,
    "ndi": read_ndi,
    "motive": read_motive,
}


def read_log(
    path: str | Path, fmt: str, body: str | None = None, rate_hz: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Times (s) and poses (m) of the log at ``path`` in format ``fmt`` (a key of
    READERS); ``body``: which rigid body of a Motive export, or which tool of an NDI
    one; ``rate_hz``: the log's time column counts frames at this rate (Hz)."""
    if fmt not in READERS:
        raise PoseFormatError(f"--format {fmt!r}: expected one of {', '.join(READERS)}")
    if body is not None and fmt not in ("motive", "ndi"):
        raise PoseFormatError(f"--body {body!r} picks a rigid body of a Motive export or a "
                              f"tool of an NDI one, not of a {fmt} log")  # fmt: skip
    if rate_hz is not None and not (np.isfinite(rate_hz) and rate_hz > 0):
        raise PoseFormatError(f"--rate {rate_hz}: expected the counter's frames per second, > 0")
    path = Path(path)
    if path.is_dir():
        raise PoseFormatError(f"pose log {path} is a folder: expected a file")
    if not path.exists():
        raise PoseFormatError(f"pose log {path}: no such file")
    if not path.is_file():  # a FIFO would block for ever, /dev/zero fill the memory
        raise PoseFormatError(f"pose log {path}: not a regular file (a device, FIFO or socket)")
    size = path.stat().st_size
    if size > MAX_LOG_BYTES:
        raise PoseFormatError(f"pose log {path}: {size / 2**20:.0f} MiB, more than the "
                              f"{MAX_LOG_BYTES >> 20} MiB a log may have; split it")  # fmt: skip
    try:
        if fmt == "ndi":  # its Frame column, when it has no Time, is the counter
            return read_ndi(path, body, rate_hz)
        t, T = read_motive(path, body) if fmt == "motive" else READERS[fmt](path)
        return (t / rate_hz if rate_hz is not None else t), T
    except UnicodeDecodeError as e:  # any reader, whatever it reads the text with
        raise PoseFormatError(f"pose log {path}: not UTF-8 text (byte at {e.start})") from None
    except csv.Error as e:  # a field past the csv module's limit (128 KiB), a NUL byte
        raise PoseFormatError(f"pose log {path}: not a CSV table ({e})") from None
