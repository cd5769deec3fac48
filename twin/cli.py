"""The ``twin`` command line.

Errors in what the user gave (a scenario key, a joint value, a resolution, a
path) print one line and exit with status 2, without a traceback.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from twin.config import ConfigError


class UsageError(Exception):
    """A command-line error: printed as one line, exit status 2."""


def _out_dir(path: str, force: bool) -> Path:
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out} is a file: expected a folder")
    if out.is_dir() and any(out.iterdir()) and not force:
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
    return out


def cmd_render(args: argparse.Namespace) -> int:
    from twin.render import render_scenario
    from twin.scenario import load_scenario
    from twin.sim import build_sim

    if args.frames is not None and args.frames < 1:
        raise UsageError(f"--frames {args.frames}: expected an integer >= 1")
    scenario = load_scenario(args.scenario).with_overrides(
        frames=args.frames, noise=None if args.noise is None else args.noise == "on", tool=args.tool
    )
    backend = build_sim(scenario)  # validates everything before --out is touched
    out = _out_dir(args.out, args.force)

    def progress(config: str, k: int, n: int) -> None:
        print(f"\r{config}: frame {k}/{n}", end="" if k < n else "\n", file=sys.stderr, flush=True)

    count = render_scenario(scenario, out, backend, progress)
    streams = ", ".join(backend.camera.streams)
    print(f"wrote {count} framesets ({streams}) of {scenario.id} to {out}")
    return 0


def _bench_scenario(args: argparse.Namespace):
    """The scenario (and its file) of a new run: name or --quick, --trackers, --seed."""
    from dataclasses import replace

    from twin.protocol import load_bench
    from twin.runner import validate
    from twin.scenario import find_scenario

    source = find_scenario("quick-v1" if args.quick else args.scenario)
    names = args.trackers.split(",") if args.trackers else None
    scenario = load_bench(str(source)).select(names)
    if args.seed is not None:
        if args.seed < 0:
            raise UsageError(f"--seed {args.seed}: expected an integer >= 0")
        scenario = replace(scenario, seed=args.seed)
    validate(scenario)
    return scenario, source


def _progress(label: str, k: int, n: int, fps: float) -> None:
    bar = "#" * int(20 * k / max(n, 1))
    print(
        f"\r{label:<40} [{bar:<20}] {k}/{n} {fps:5.1f} frames/s",
        end="",
        file=sys.stderr,
        flush=True,
    )
    if k >= n:
        print(file=sys.stderr)


def _hardware_backend(args: argparse.Namespace, scenario):
    """The hardware backend from --port, --camera, --gt, --record, checked against the scenario."""
    if not args.port or not args.camera:
        raise UsageError(
            "--backend hardware needs --port PORT (the arm; `twin hw check` lists them, "
            "`twin hw emulate` serves an emulator) and --camera SERIAL|FILE.db3"
        )
    try:
        from hardware.session import HardwareBackend, HardwareSetupError
    except ImportError as e:
        raise UsageError(f'--backend hardware: {e}; pip install ".[hardware]"') from None
    from hardware.serial_arm import ArmError
    from twin.runner import group_trackers

    backend = HardwareBackend(args.port, args.camera, args.gt, args.record, args.calibration)
    try:
        backend.check(scenario, group_trackers(scenario))
        backend.arm()  # connect and home now: a wrong port fails before anything is written
    except (HardwareSetupError, ArmError) as e:
        raise UsageError(str(e)) from None
    return backend


def cmd_bench(args: argparse.Namespace) -> int:
    """Run the paper's protocol for every tracker of a scenario, then analyse and report."""
    from dataclasses import replace

    from twin.analysis import analyse
    from twin.interfaces import StreamEnded
    from twin.protocol import load_bench
    from twin.recording import ResumeError
    from twin.report import write_report
    from twin.runner import run_bench, validate

    hardware_only = (args.port, args.camera, args.gt, args.record, args.calibration)
    if args.backend == "sim" and any(hardware_only):
        raise UsageError(
            "--port, --camera, --gt, --record and --calibration are for --backend hardware"
        )
    if args.resume:
        out = Path(args.resume)
        try:
            meta = json.loads((out / "run.json").read_text())
        except (OSError, ValueError):
            raise UsageError(f"--resume {out}: no readable run.json, not a run folder") from None
        if meta.get("backend", "sim") != args.backend:
            raise UsageError(
                f"--resume {out}: a {meta.get('backend')} run; "
                f"resume it with --backend {meta.get('backend')}"
            )
        if args.camera and args.camera.endswith(".db3"):
            raise UsageError(
                f"--resume with --camera {args.camera}: the playback would start "
                "again at its first frame; run the scenario anew"
            )
        source = Path(meta.get("scenario_file", meta["scenario"]))
        if meta.get("scenario_sha256") and _sha256(source) != meta["scenario_sha256"]:
            raise UsageError(f"--resume {out}: {source} has changed since the run started")
        scenario = replace(
            load_bench(str(source)).select(list(meta["trackers"])), seed=meta["seed"]
        )
        validate(scenario)
    else:
        scenario, source = _bench_scenario(args)
    backend = _hardware_backend(args, scenario) if args.backend == "hardware" else None
    if not args.resume:
        try:
            out = _out_dir(args.out or f"runs/{scenario.id}", args.force)
        except UsageError:
            if backend is not None:
                backend.close()  # the arm was connected and homed: release its port
            raise
    errors: tuple[type[BaseException], ...] = (StreamEnded,)
    if backend is not None:
        from hardware.serial_arm import ArmError

        errors = (StreamEnded, ArmError, RuntimeError, ValueError)
    try:
        meta = run_bench(
            scenario,
            out,
            _progress,
            resume=bool(args.resume),
            source={"scenario_file": str(source.resolve()), "scenario_sha256": _sha256(source)},
            backend=backend,
        )
    except ResumeError as e:
        raise UsageError(str(e)) from None
    except KeyboardInterrupt:
        print(
            f"\ntwin bench: interrupted; the frames recorded so far are in {out}", file=sys.stderr
        )
        analyse(out)
        write_report(out)
        return 130
    except errors as e:
        # the rig failed mid-run (a port gone, a recording too short): keep what was recorded
        analyse(out)
        write_report(out)
        raise UsageError(f"{e}; the frames recorded so far are in {out}") from None
    finally:
        if backend is not None:
            backend.close()
    analyse(out)
    md, page = write_report(out)
    print(
        f"\n{scenario.id}: {len(scenario.trackers)} trackers in {meta['wall_s']:.0f} s "
        f"(real-time factor {meta['real_time_factor']:.2f}); report {md}"
    )
    return 0


def _sha256(path: Path) -> str:
    import hashlib

    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return ""


def cmd_report(args: argparse.Namespace) -> int:
    from twin.analysis import analyse
    from twin.report import write_report

    run = Path(args.run_dir)
    if not (run / "frames.csv").exists() or not (run / "run.json").exists():
        raise UsageError(f"{run} is not a run folder: expected run.json and frames.csv in it")
    analyse(run)
    md, page = write_report(run)
    print(f"wrote {md} and {page}")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from twin.compare import compare_runs

    text = compare_runs(Path(args.run_a), Path(args.run_b))
    print(text, end="")
    if args.out:
        Path(args.out).write_text(text)
    return 0


def cmd_scenarios(args: argparse.Namespace) -> int:
    import tomllib

    from twin.scenario import SCENARIOS_DIR

    for path in sorted(SCENARIOS_DIR.glob("*.toml")):
        raw = tomllib.loads(path.read_text())
        print(f"{path.stem:<20} {raw.get('kind', 'render'):<9} {raw.get('description', '')}")
    return 0


def cmd_gt_fit(args: argparse.Namespace) -> int:
    """GT file from scans: the camera-world scan and one tool-world scan per configuration."""
    from twin.rig import SimRig
    from twin.scan import ScanError, gt_from_scans
    from twin.transforms import invert

    scans = {}
    for item in args.scan:
        config, sep, path = item.partition("=")
        if not sep or not config or not path:
            raise UsageError(f"--scan {item!r}: expected CONFIG=FILE, e.g. C1=scans/c1.ply")
        scans[config] = path
    rig = SimRig("active")  # the CAD: each lens on the camera support
    T_C_L = {s: invert(rig.T_M_C()) @ rig.T_M_lens(s) for s in ("color", "ir1", "ir2", "depth")}
    try:
        gt = gt_from_scans(args.camera_scan, scans, T_C_L)
    except ScanError as e:
        raise UsageError(str(e)) from None
    Path(args.out).write_text(json.dumps(gt, indent=1))
    print(f"wrote the GT of {len(scans)} configurations to {args.out}")
    return 0


def cmd_gt_qualify(args: argparse.Namespace) -> int:
    """The paper's qualification protocol on the twin; prints and saves Table 1."""
    import numpy as np

    from metrics.results import json_safe
    from twin.qualification import qualify
    from twin.scenario import load_scenario

    injected = np.array(args.injected_mm, float) * 1e-3
    configs = [c.q for c in load_scenario("render-v1").configurations]
    q = qualify(
        configs, args.repetitions, injected, np.random.default_rng(args.seed), args.u_ref_mm * 1e-3
    )
    b = q.budget
    print("component   m/mm   m_abs/mm   s/mm   u/mm   U/mm")
    for i, axis in enumerate("xyz"):
        print(f"  d{axis}    {b.bias[i] * 1e3:7.4f} {b.mean_abs[i] * 1e3:8.3f} {b.s[i] * 1e3:7.3f} "
              f"{b.u[i] * 1e3:6.3f} {b.U[i] * 1e3:6.3f}")  # fmt: skip
    print(f"U_3D (95 %, k = 2) = {b.U_3d * 1e3:.3f} mm from {b.n} discrepancy samples")
    if args.out:
        Path(args.out).write_text(json.dumps(json_safe(b.to_dict()), indent=1))
    return 0


def cmd_hw_emulate(args: argparse.Namespace) -> int:
    """Serve the arm firmware's emulator on a pseudo-terminal until Ctrl-C."""
    import time

    from hardware.emulator import ArmEmulator

    emulator = ArmEmulator()
    print(f"arm emulator on {emulator.port} (twin-arm 1.0); Ctrl-C to stop", flush=True)
    try:
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        emulator.close()
    return 0


def cmd_hw_rehearse(args: argparse.Namespace) -> int:
    """A hardware run rehearsed on the twin: the twin's run, its frames as a .db3, its GT file."""
    from twin.analysis import analyse
    from twin.rehearsal import rehearse
    from twin.report import write_report

    scenario, source = _bench_scenario(args)
    out = _out_dir(args.out, args.force)
    try:
        meta = rehearse(
            scenario,
            out,
            _progress,
            source={"scenario_file": str(source.resolve()), "scenario_sha256": _sha256(source)},
        )
    except ImportError as e:
        raise UsageError(f'{e}; pip install ".[hardware]"') from None
    analyse(out / "sim")
    write_report(out / "sim")
    names = ",".join(r.name for r in scenario.trackers)
    print(
        f"\nwrote the twin's run to {out / 'sim'}, {meta['framesets']} framesets to "
        f"{meta['recording']} and the GT to {out / 'gt.json'}; replay them on the hardware "
        f"path with `twin hw emulate` and\n  twin bench --backend hardware --scenario "
        f"{source} --trackers {names} --seed {scenario.seed} --port PORT "
        f"--camera {meta['recording']} --gt {out / 'gt.json'} --out {out / 'hardware'}"
    )
    return 0


def cmd_hw_check(args: argparse.Namespace) -> int:
    """List the serial ports (and a twin-arm's version on each) and the RealSense devices."""
    try:
        from serial.tools import list_ports
    except ImportError:
        raise UsageError('twin hw check needs pyserial: pip install ".[hardware]"') from None
    from hardware.serial_arm import ArmError, SerialArm

    ports = [(p.device, p.description) for p in list_ports.comports()]
    ports += [(port, "given with --port") for port in args.port or []]
    print(f"serial ports: {len(ports) or 'none'}")
    for device, description in ports:
        try:
            arm = SerialArm(device, timeout=0.5, configure=False)
            what = arm.version
            arm.close()
        except (ArmError, OSError) as e:
            what = f"no twin-arm ({e})"
        print(f"  {device}: {description}; {what}")
    try:
        import pyrealsense2 as rs
    except ImportError:
        print('RealSense: pyrealsense2 is not installed (pip install ".[hardware]")')
        return 0
    devices = list(rs.context().query_devices())
    print(f"RealSense devices: {len(devices) or 'none'}")
    for d in devices:
        info = {
            k: d.get_info(getattr(rs.camera_info, k))
            for k in ("name", "serial_number", "firmware_version")
        }
        print(
            f"  {info['name']} serial {info['serial_number']} firmware {info['firmware_version']}"
        )
    return 0


def cmd_trackers(args: argparse.Namespace) -> int:
    """List the registered tracking methods with their tool, streams and settings."""
    import trackers  # noqa: F401  (registers the methods)
    from trackers.base import REGISTRY, settings

    for name in sorted(REGISTRY):
        entry = REGISTRY[name]
        streams = ", ".join(entry.streams) or "(a pose log)"
        print(f"{name}: {entry.description}")
        print(f"  tool {entry.tool}; streams {streams}")
        for key, value in settings(entry.config()).items():
            print(f"  {key} = {value!r}")
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise UsageError(
            "twin view needs a display and none is set (DISPLAY, WAYLAND_DISPLAY); "
            "use `twin render` for headless frames"
        )
    import mujoco.viewer

    from twin.rig import SimRig

    rig = SimRig(args.tool)
    mujoco.viewer.launch(rig.model, rig.data)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="twin", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("render", help="render a scenario to BOP scene folders, one per stream")
    p.add_argument("--scenario", required=True, help="scenario file, or a name in scenarios/")
    p.add_argument("--out", required=True, help="output folder (new or empty)")
    p.add_argument("--frames", type=int, help="frames per configuration (overrides the scenario)")
    p.add_argument(
        "--noise", choices=("on", "off"), help="sensor model on, or off for exact frames"
    )
    p.add_argument("--tool", choices=("image-target", "passive", "active"), help="tool to mount")
    p.add_argument("--force", action="store_true", help="write into a non-empty --out")
    p.set_defaults(func=cmd_render)

    p = sub.add_parser("bench", help="run the paper's protocol for every tracker (the main job)")
    p.add_argument(
        "--scenario", default="paper", help="bench scenario (default paper: its newest version)"
    )
    p.add_argument("--trackers", help="comma-separated subset of the scenario's trackers")
    p.add_argument("--backend", default="sim", choices=("sim", "hardware"))
    p.add_argument("--out", help="run folder (default runs/<scenario id>)")
    p.add_argument("--seed", type=int, help="override the scenario's seed")
    p.add_argument("--quick", action="store_true", help="the reduced protocol (scenario quick-v1)")
    p.add_argument("--force", action="store_true", help="write into a non-empty --out")
    p.add_argument("--resume", metavar="RUN_DIR", help="continue a stopped run in RUN_DIR")
    p.add_argument("--port", help="hardware: the arm's serial port (or `twin hw emulate`'s)")
    p.add_argument("--camera", help="hardware: a RealSense serial number, or a .db3 to play back")
    p.add_argument("--gt", help="hardware: the GT file of the static configurations (twin gt fit)")
    p.add_argument("--record", metavar="DIR", help="hardware: record the live streams to DIR")
    p.add_argument(
        "--calibration", help="hardware: the arm's drive calibration (hardware/calibration.toml)"
    )
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("report", help="recompute results.json and the report of a run folder")
    p.add_argument("run_dir")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("compare", help="two runs side by side (sim against hardware, two settings)")
    p.add_argument("run_a")
    p.add_argument("run_b")
    p.add_argument("--out", help="also write the table to this file")
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("scenarios", help="list the scenarios")
    p.set_defaults(func=cmd_scenarios)

    gt = sub.add_parser("gt", help="ground truth from 3D scans, and its qualification")
    gsub = gt.add_subparsers(dest="gt_command", required=True)
    p = gsub.add_parser("fit", help="fit the sphere triplets of scans and write the GT file")
    p.add_argument("--camera-scan", required=True, help="scan of the world and camera triplets")
    p.add_argument("--scan", action="append", required=True, help="CONFIG=FILE: a tool-world scan")
    p.add_argument("--out", required=True, help="GT file (JSON)")
    p.set_defaults(func=cmd_gt_fit)
    p = gsub.add_parser("qualify", help="the paper's qualification (Table 1) on simulated scans")
    p.add_argument("--injected-mm", type=float, nargs=3, default=(0.225, 0.240, 0.195))
    p.add_argument("--u-ref-mm", type=float, default=0.0)
    p.add_argument("--repetitions", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", help="save the budget (JSON, m)")
    p.set_defaults(func=cmd_gt_qualify)

    hw = sub.add_parser("hw", help="the hardware backend's tools")
    hsub = hw.add_subparsers(dest="hw_command", required=True)
    p = hsub.add_parser(
        "emulate", help="serve the arm firmware emulator on a pty and print its port"
    )
    p.set_defaults(func=cmd_hw_emulate)
    p = hsub.add_parser(
        "rehearse", help="run a scenario on the twin and record its frames (.db3) and GT file"
    )
    p.add_argument("--scenario", default="paper", help="bench scenario (default paper)")
    p.add_argument("--trackers", help="trackers of one tool and camera setting")
    p.add_argument("--quick", action="store_true", help="the reduced protocol (scenario quick-v1)")
    p.add_argument("--seed", type=int, help="override the scenario's seed")
    p.add_argument("--out", required=True, help="folder for sim/, camera.db3 and gt.json")
    p.add_argument("--force", action="store_true", help="write into a non-empty --out")
    p.set_defaults(func=cmd_hw_rehearse)
    p = hsub.add_parser("check", help="list serial ports and RealSense devices with their versions")
    p.add_argument(
        "--port", action="append", help="also probe this port (a pty such as the emulator's)"
    )
    p.set_defaults(func=cmd_hw_check)

    p = sub.add_parser("trackers", help="list the tracking methods and their settings")
    p.set_defaults(func=cmd_trackers)

    p = sub.add_parser("view", help="open MuJoCo's viewer on the rig (needs a display)")
    p.add_argument("--tool", default="active", choices=("image-target", "passive", "active"))
    p.set_defaults(func=cmd_view)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (UsageError, ConfigError, FileNotFoundError) as e:
        print(f"twin {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"twin {args.command}: interrupted; what was written is kept", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
