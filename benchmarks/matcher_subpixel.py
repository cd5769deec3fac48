"""The matched depth's whole pixels (docs/real-cameras.md): a wall facing the ideal
D435i (no rig errors) from 0.3 to 3 m, its noise-free dot pair matched by SGBM with
the D4's disparity noise drawn on it (``matcher_noise = "d4"``), its fraction of a
pixel SGBM's or the geometry's (``matcher_subpixel``): the wall's offset over the
central 100 x 100 px (mm, and as disparity, px) against the disparity's fraction.
The twin's own exact geometry is the truth: no measurement enters.

``MUJOCO_GL=egl python benchmarks/matcher_subpixel.py [--modes 640x480,848x480] [--docs]``
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import record  # noqa: E402  (this folder's: the machine line)

from twin.bench.characterise import characterise
from twin.camera_spec import load_camera_spec
from twin.sensor_model import DepthNoise

DISTANCES = [round(0.3 + 0.1 * k, 1) for k in range(28)]


def modes(text: str) -> list[tuple[int, int]]:
    """``640x480,848x480`` as (width, height) pairs."""
    try:
        out = [tuple(int(v) for v in mode.split("x")) for mode in text.split(",")]
    except ValueError:
        out = []
    if not out or any(len(m) != 2 or min(m) <= 0 for m in out):
        raise argparse.ArgumentTypeError(f"{text!r}: want depth modes WxH, e.g. 640x480,848x480")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--modes", type=modes, default="640x480,848x480",
                    help="depth modes WxH (comma list)")  # fmt: skip
    ap.add_argument("--frames", type=int, default=3, help="frames per wall")
    ap.add_argument("--docs", action="store_true", help="write benchmarks/results/...md")
    args = ap.parse_args()
    spec = load_camera_spec()
    lines = []
    for size in args.modes:
        mode = f"{size[0]}x{size[1]}"
        fb = spec.mode("depth", size).intrinsics.fx * spec.baseline
        rows, worst = [], {}
        for distance in DISTANCES:
            row = [f"{distance:.1f}", f"{fb / distance:.2f}"]
            for subpixel in ("sgbm", "geometry"):
                noise = DepthNoise(source="matcher", matcher_noise="d4", matcher_subpixel=subpixel)
                q = characterise(size, distance, 0.0, None, noise, np.random.default_rng(0),
                                 args.frames, spec=spec, source="matcher",
                                 roi_px=(100, 100))  # fmt: skip
                z = distance + q.z_accuracy_mm * 1e-3
                px = fb / z - fb / distance
                worst[subpixel] = max(worst.get(subpixel, 0.0), abs(px))
                row += [f"{q.z_accuracy_mm:+.1f}", f"{px:+.3f}"]
            rows.append(row)
        lines += [f"{mode} (f B = {fb:.2f} px m), the wall's offset:", ""]
        lines += record.table(["distance, m", "disparity, px", "SGBM, mm", "px",
                               "refined, mm", "px"], rows)  # fmt: skip
        lines += ["", f"Largest offset as disparity: SGBM {worst['sgbm']:.2f} px, refined "
                  f"{worst['geometry']:.3f} px.", ""]  # fmt: skip
    print("\n".join(lines))
    if args.docs:
        named = ",".join(f"{w}x{h}" for w, h in args.modes)
        record.write("matcher_subpixel", "MUJOCO_GL=egl python benchmarks/matcher_subpixel.py "
                     f"--modes {named} --docs", lines)  # fmt: skip


if __name__ == "__main__":
    sys.exit(main())
