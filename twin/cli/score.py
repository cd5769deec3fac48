"""``twin score``: an external tracker's pose log scored against a run's GT."""

from __future__ import annotations

import argparse
from pathlib import Path

from twin.cli.common import UsageError, out_dir

#: A log's format from its file name when --format is not given.
BY_SUFFIX = {".tum": "tum", ".txt": "tum"}


def cmd_score(args: argparse.Namespace) -> int:
    from trackers.pose_formats import READERS, PoseFormatError, read_log
    from twin.bench.score import score_log
    from twin.report.analysis import analyse
    from twin.report.document import write_report
    from twin.run_folder import read_meta

    log = Path(args.pose_log)
    fmt = args.format or BY_SUFFIX.get(log.suffix, "csv")
    if fmt not in READERS:
        raise UsageError(f"--format {fmt!r}: expected one of {', '.join(READERS)}")
    if args.tolerance_ms is not None and not args.tolerance_ms > 0:
        raise UsageError(f"--tolerance-ms {args.tolerance_ms}: expected a time > 0 ms")
    read_meta(Path(args.run))  # a run folder, before anything is read or written
    try:
        t, T = read_log(log, fmt)
    except PoseFormatError as e:
        raise UsageError(str(e)) from None
    out = out_dir(args.out or f"{Path(args.run)}-{log.stem}", args.force)
    scored = score_log(
        Path(args.run), t, T, out, args.tracker, args.align, args.sync,
        None if args.tolerance_ms is None else args.tolerance_ms * 1e-3,
        {"pose_log": str(log.resolve()), "format": fmt},
    )  # fmt: skip
    results = analyse(out)
    write_report(out)
    static = results["trackers"].get("external", {}).get("static", {}).get("overall", {})
    tre = static.get("tre", {}).get("norm", {}).get("mean")
    line = f"scored {scored.matched} of {scored.frames} frames of {args.run}"
    if args.sync:
        line += f"; clock offset {scored.offset_s * 1e3:+.1f} ms"
    if scored.align_rms is not None:
        line += f"; aligned, RMS {scored.align_rms * 1e3:.3f} mm"
    if tre is not None:
        line += f"; static TRE {tre * 1e3:.3f} mm"
    print(f"{line}; report {out / 'report.md'}")
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    from trackers.pose_formats import READERS

    p = sub.add_parser("score", help="score an external tracker's pose log against a run's GT")
    p.add_argument("pose_log", help="the tracker's log (see --format)")
    p.add_argument("--run", required=True, help="the run folder whose GT scores it")
    p.add_argument(
        "--format",
        choices=tuple(READERS),
        help="the log's format (default: tum for .tum/.txt, else csv); trackers/pose_formats.py",
    )
    p.add_argument("--tracker", help="whose GT rows of the run (default: its first tracker)")
    p.add_argument("--align", action="store_true", help="align the log's frame to L (rigid)")
    p.add_argument("--sync", action="store_true", help="find the clock offset from the speed")
    p.add_argument("--tolerance-ms", type=float, help="match within (default: half a frame)")
    p.add_argument("--out", help="the scored run folder (default RUN-<log name>)")
    p.add_argument("--force", action="store_true", help="write into a non-empty --out")
    p.set_defaults(func=cmd_score)
