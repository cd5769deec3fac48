"""An external tracker's pose log scored from Python against the GT of a run of the
twin (``twin score``)."""

from __future__ import annotations

from pathlib import Path

from twin.api.benchmark import report
from twin.errors import TwinError, UsageError
from twin.results import Results

#: A pose log's format from its file name when none is given.
LOG_FORMAT_BY_SUFFIX = {".tum": "tum", ".txt": "tum"}


def score(
    pose_log: str | Path,
    run_dir: str | Path,
    *,
    fmt: str | None = None,
    out: str | Path | None = None,
    tracker: str | None = None,
    align: bool = False,
    sync: bool = False,
    tolerance_s: float | None = None,
    t_offset: float | None = None,
    registration: str | Path | None = None,
    body: str | None = None,
    rate_hz: float | None = None,
    force: bool = False,
    align_on: str | None = None,
):
    """Score an external tracker's pose log against the GT of the run in ``run_dir``,
    matched by timestamp, into a run folder with its results and report.

    A log that matches too few of the run's frames, or whose clock visibly disagrees
    with the run's, is refused (`twin.bench.score.ScoreError`) before ``out`` is made.

    Parameters
    ----------
    pose_log : str or Path
        The tracker's log (the formats: docs/pose-logs).
    run_dir : str or Path
        The run whose ground truth scores it.
    fmt : str, optional
        One of ``twin.trackers.pose_formats.READERS`` (default from the suffix, else csv).
    out : str or Path, optional
        The scored run folder (default ``<run>-<log name>``).
    tracker : str, optional
        Whose ground-truth rows of the run (default its first tracker).
    align : bool
        Register the log's frame to the lens frame by a rigid fit on every frame
        (absorbing any constant error with it).
    sync : bool
        Find the clock offset from the tooltip's speed (refused when the evidence is
        weak or ambiguous).
    tolerance_s : float, optional
        Match within this many seconds (default half a frame).
    t_offset : float, optional
        A known clock offset, s, added to the log's times.
    registration : str or Path, optional
        A known ``T_L_log`` (m): JSON ``{"T_L_log": ...}`` or four lines of four numbers.
    body : str, optional
        The rigid body of a Motive export (or the tool of an NDI one) that holds several.
    rate_hz : float, optional
        Read the log's times as frame numbers at this rate (a counter, not seconds).
    force : bool
        Write into a non-empty ``out``.
    align_on : str, optional
        Fit the alignment on one part of the run (``static``, ``dynamic``, a
        configuration such as ``C1``, or ``A:B`` s on the run's clock) and score the rest.

    Returns
    -------
    tuple
        ``(the match, a twin.bench.score.Scored; the scored results, a Results)``.
    """
    import shutil

    import numpy as np

    from twin.bench.score import read_registration, score_log
    from twin.output import not_an_input, release_lock
    from twin.run_folder import read_run
    from twin.run_writer import make_out_dir
    from twin.trackers.pose_formats import READERS, PoseFormatError, read_log

    log, run_dir = Path(pose_log), Path(run_dir)
    fmt = fmt or LOG_FORMAT_BY_SUFFIX.get(log.suffix, "csv")
    if fmt not in READERS:
        raise UsageError(f"--format {fmt!r}: expected one of {', '.join(READERS)}")
    if tolerance_s is not None and not tolerance_s > 0:
        raise UsageError(f"--tolerance-ms {tolerance_s * 1e3:g}: expected a time > 0 ms")
    read_run(run_dir)  # a run folder, before anything is read or written
    folder = Path(out if out is not None else f"{run_dir}-{log.stem}")
    not_an_input(folder, [run_dir, log, *([registration] if registration else [])])
    try:
        t, T = read_log(log, fmt, body, rate_hz)
    except PoseFormatError as e:
        raise UsageError(str(e)) from None
    if t_offset is not None and not np.isfinite(t_offset):
        raise UsageError(f"--t-offset {t_offset}: expected a finite number of seconds")
    T_L_log = read_registration(registration) if registration is not None else None
    new = not folder.exists()
    make_out_dir(folder, force)
    try:
        scored = score_log(run_dir, t, T, folder, tracker, align, sync, tolerance_s,
                           {"pose_log": str(log), "format": fmt,
                            **({"body": body} if body else {}),
                            **({"rate_hz": rate_hz} if rate_hz else {})},
                           t_offset, T_L_log, align_on)  # fmt: skip
    except TwinError:
        if new:  # refused before anything was written into it: leave no empty --out
            shutil.rmtree(folder, ignore_errors=True)
        raise
    finally:
        release_lock(folder)
    report(folder)
    return scored, Results.load(folder)
