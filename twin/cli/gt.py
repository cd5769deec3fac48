"""``twin gt fit`` and ``twin gt qualify``: ground truth from 3D scans, and the
qualification of that procedure (paper, Table 1)."""

from __future__ import annotations

import argparse
import json

from twin.cli.common import UsageError, at_least, finite_nonneg, out_file
from twin.output import write_json
from twin.tools import get_tool


def cmd_gt_fit(args: argparse.Namespace) -> int:
    """GT file from scans: the camera-world scan and one tool-world scan per configuration."""
    from twin.gt.scan import ScanError, gt_from_scans
    from twin.sim.rig import SimRig
    from twin.transforms import invert

    scans = {}
    for item in args.scan:
        config, sep, path = item.partition("=")
        if not sep or not config or not path:
            raise UsageError(f"--scan {item!r}: expected CONFIG=FILE, e.g. C1=scans/c1.ply")
        if config in scans:
            raise UsageError(f"--scan {config} is given twice ({scans[config]}, {path})")
        scans[config] = path
    out = out_file(args.out, [args.camera_scan, *scans.values()])
    rig = SimRig(get_tool("active"))  # the CAD: each lens on the camera support
    T_C_L = {s: invert(rig.T_M_C()) @ rig.T_M_lens(s) for s in ("color", "ir1", "ir2", "depth")}
    try:
        gt = gt_from_scans(args.camera_scan, scans, T_C_L)
    except ScanError as e:
        raise UsageError(str(e)) from None
    write_json(out, gt)
    print(f"wrote the GT of {len(scans)} configurations to {args.out}")
    return 0


def cmd_gt_qualify(args: argparse.Namespace) -> int:
    """The paper's qualification protocol on the twin; prints and saves Table 1."""
    import numpy as np

    from twin.bench.qualification import qualify
    from twin.metrics.results import json_safe
    from twin.scenario import load_scenario

    at_least(args.repetitions, 2, "--repetitions")  # a repeatability needs two scans
    finite_nonneg(args.u_ref_mm, "--u-ref-mm")
    finite_nonneg(list(args.injected_mm), "--injected-mm", "three finite numbers")
    at_least(args.seed, 0, "--seed")
    out = out_file(args.out) if args.out else None
    injected = np.array(args.injected_mm, float) * 1e-3
    configs = [c.q for c in load_scenario("render-v1").configurations]
    q = qualify(
        configs, args.repetitions, injected, np.random.default_rng(args.seed), args.u_ref_mm * 1e-3
    )
    b = q.budget
    if out:
        write_json(out, json_safe(b.to_dict()))
    if args.json:
        print(json.dumps(json_safe(b.to_dict()), indent=1))
        return 0
    print("component   m/mm   m_abs/mm   s/mm   u/mm   U/mm")
    for i, axis in enumerate("xyz"):
        print(f"  d{axis}    {b.bias[i] * 1e3:7.4f} {b.mean_abs[i] * 1e3:8.3f} {b.s[i] * 1e3:7.3f} "
              f"{b.u[i] * 1e3:6.3f} {b.U[i] * 1e3:6.3f}")  # fmt: skip
    print(f"U_3D (95 %, k = 2) = {b.U_3d * 1e3:.3f} mm from {b.n} discrepancy samples")
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    gt = sub.add_parser("gt", help="ground truth from 3D scans, and its qualification")
    gsub = gt.add_subparsers(dest="gt_command", required=True)
    p = gsub.add_parser("fit", help="fit the sphere triplets of scans and write the GT file")
    p.add_argument("--camera-scan", required=True, help="scan of the world and camera triplets")
    p.add_argument("--scan", action="append", required=True, help="CONFIG=FILE: a tool-world scan")
    p.add_argument("--out", required=True, help="GT file (JSON)")
    p.set_defaults(func=cmd_gt_fit)
    p = gsub.add_parser("qualify", help="the paper's qualification (Table 1) on simulated scans")
    p.add_argument(
        "--injected-mm",
        type=float,
        nargs=3,
        default=(0.225, 0.240, 0.195),
        help="SD per axis (mm) of the error injected into the operational scans",
    )
    p.add_argument("--u-ref-mm", type=float, default=0.0, help="the reference's type-B u, mm")
    p.add_argument("--repetitions", type=int, default=10, help="scans per configuration")
    p.add_argument("--seed", type=int, default=0, help="seed of the simulated scans")
    p.add_argument("--out", help="save the budget (JSON, m)")
    p.add_argument("--json", action="store_true", help="print the budget as JSON (m)")
    p.set_defaults(func=cmd_gt_qualify)
