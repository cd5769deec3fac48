"""``twin score``: an external tracker's pose log scored against a run's GT."""

from __future__ import annotations

import argparse
from pathlib import Path


def cmd_score(args: argparse.Namespace) -> int:
    import twin.api
    from twin.report.tables import offset_text

    tolerance = None if args.tolerance_ms is None else args.tolerance_ms * 1e-3
    scored, results = twin.api.score(
        args.pose_log, args.run, fmt=args.format, out=args.out, tracker=args.tracker,
        align=args.align, sync=args.sync, tolerance_s=tolerance, t_offset=args.t_offset,
        registration=args.registration, body=args.body, rate_hz=args.rate, force=args.force,
        align_on=args.align_on,
    )  # fmt: skip
    out = Path(args.out or f"{Path(args.run)}-{Path(args.pose_log).stem}")
    external = results.static().get("external")
    tre = external.overall.get("tre", {}).get("norm", {}).get("mean") if external else None
    line = f"scored {scored.matched} of {scored.frames} frames of {args.run}"
    if scored.offset_from != "none":
        line += f"; clock offset {offset_text(scored.offset_s)} ({scored.offset_from}"
        if scored.offset_from == "found":
            line += f", speed correlation {scored.peak:.2f}, next peak {scored.second_peak:.2f}"
        line += ")"
    if args.registration:
        line += f"; registered by {args.registration} (a constant error stays in the TRE)"
    if scored.align_rms is not None and args.align_on:
        line += (f"; aligned on {args.align_on}, RMS {scored.align_rms * 1e3:.3f} mm, scored on "
                 "the rest")  # fmt: skip
    elif scored.align_rms is not None:
        line += (f"; aligned, RMS {scored.align_rms * 1e3:.3f} mm (the alignment absorbs any "
                 "constant error)")  # fmt: skip
    if tre is not None:
        line += f"; static TRE {tre * 1e3:.3f} mm"
    print(f"{line}; report {out / 'report.md'}")
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    from twin.trackers.pose_formats import READERS

    p = sub.add_parser("score", help="score an external tracker's pose log against a run's GT")
    p.add_argument("pose_log", help="the tracker's log (see --format)")
    p.add_argument("--run", required=True, help="the run folder whose GT scores it")
    p.add_argument(
        "--format",
        choices=tuple(READERS),
        help="the log's format (default: tum for .tum/.txt, else csv; twin.trackers.pose_formats)",
    )
    p.add_argument("--tracker", help="whose GT rows of the run (default: its first tracker)")
    p.add_argument(
        "--body",
        help="the rigid body of a Motive export, or the tool (ToolInfo or port) of an NDI "
        "sample log, that holds several",
    )
    p.add_argument(
        "--rate",
        type=float,
        metavar="HZ",
        help="the log's times are frame numbers at HZ frames/s (a counter, not seconds); an "
        "NDI log without a Time column needs it",
    )
    p.add_argument("--align", action="store_true", help="align the log's frame to L (rigid)")
    p.add_argument(
        "--align-on", metavar="PART",
        help="align on one part of the run and score the rest: static, dynamic, a "
        "configuration (C1) or A:B seconds on the run's clock",
    )  # fmt: skip
    p.add_argument(
        "--registration",
        metavar="FILE",
        help='a known T_L_log (m) instead of --align: JSON {"T_L_log": [[...]]} or four '
        "lines of four numbers (a hand-eye or pivot calibration's result)",
    )
    p.add_argument("--sync", action="store_true", help="find the clock offset from the speed")
    p.add_argument(
        "--t-offset", type=float, metavar="S",
        help="a known clock offset (s), added to the log's times (instead of --sync)",
    )  # fmt: skip
    p.add_argument("--tolerance-ms", type=float, help="match within (default: half a frame)")
    p.add_argument("--out", help="the scored run folder (default RUN-<log name>)")
    p.add_argument("--force", action="store_true", help="write into a non-empty --out")
    p.set_defaults(func=cmd_score)
