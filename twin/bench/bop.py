"""Rendered frames with ground truth as BOP scene folders (one per stream), or as a
BOP dataset in bop_toolkit's multi-sensor layout (``BopDatasetWriter``).

Layout (BOP, https://bop.felk.cvut.cz/datasets/ "format"), per stream:
``scene_camera.json`` (``cam_K``, ``depth_scale`` such that depth PNG x
depth_scale = mm, ``width``, ``height``, plus ``timestamp`` s and ``config``),
``scene_gt.json`` (``obj_id`` 1 = the tool, ``cam_R_m2c`` row-major,
``cam_t_m2c`` mm: the pose of the tool frame T in the lens frame),
``scene_markers.json`` (tooltip and marker centres in the lens frame, mm) and
images in ``rgb/``, ``gray/`` or ``depth/`` with 6-digit ids.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from twin.interfaces import GroundTruth, Intrinsics
from twin.output import replacing, write_bytes, write_json, write_text

IMAGE_FOLDER = {"color": "rgb", "ir1": "gray", "ir2": "gray", "depth": "depth"}
TOOL_OBJ_ID = 1
#: bop_toolkit's scripts/enumerate_test_targets.py: an object is a target of an image
#: when at least this share of its silhouette is visible.
MIN_VISIB_FRACT = 0.1
#: The sensor whose annotations the evaluation reads (``eval_sensor``), by preference.
EVAL_STREAMS = ("color", "ir1", "ir2", "depth")
#: zlib level 1: PNG stays lossless and writes 3-4x faster than the default.
PNG_PARAMS = [cv2.IMWRITE_PNG_COMPRESSION, 1]


def _mm(a: np.ndarray) -> list:
    return np.round(np.asarray(a, float) * 1000.0, 6).tolist()


def _png(path: Path, image: np.ndarray, root: Path, params: list[int] = PNG_PARAMS) -> None:
    """``image`` as the PNG ``path`` (whole or not at all) inside ``root``."""
    with replacing(path, root) as tmp:
        if not cv2.imwrite(str(tmp), image, params):
            raise OSError(f"{path}: the PNG could not be written")


class BopStreamWriter:
    """Writes one stream's scene folder under ``root/<stream>``."""

    def __init__(self, root: Path, stream: str, intr: Intrinsics, depth_scale_m: float) -> None:
        self.stream, self.intr = stream, intr
        self.root, self.dir = Path(root), Path(root) / stream
        self.images = self.dir / IMAGE_FOLDER[stream]
        self.images.mkdir(parents=True, exist_ok=True)
        self.depth_scale_mm = depth_scale_m * 1000.0
        self.camera: dict[str, dict] = {}
        self.gt: dict[str, list] = {}
        self.markers: dict[str, dict] = {}

    def add(
        self, image_id: int, image: np.ndarray, gt: GroundTruth, timestamp: float, config: str
    ) -> None:
        """Write the image and remember its camera and GT records."""
        if image.ndim == 3:
            image = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
        _png(self.images / f"{image_id:06d}.png", image, self.root)
        key = str(image_id)
        self.camera[key] = {
            "cam_K": self.intr.K.reshape(-1).tolist(),
            "depth_scale": self.depth_scale_mm,
            "width": self.intr.width,
            "height": self.intr.height,
            "timestamp": timestamp,
            "config": config,
        }
        self.gt[key] = [
            {
                "obj_id": TOOL_OBJ_ID,
                "cam_R_m2c": np.round(gt.T_L_T[:3, :3], 12).reshape(-1).tolist(),
                "cam_t_m2c": _mm(gt.T_L_T[:3, 3]),
            }
        ]
        self.markers[key] = {"tip": _mm(gt.tip_L), "markers": _mm(gt.markers_L)}

    def close(self) -> None:
        """Write the JSON files (also after an interruption: what was added is kept)."""
        for name, data in (
            ("scene_camera.json", self.camera),
            ("scene_gt.json", self.gt),
            ("scene_markers.json", self.markers),
        ):
            write_json(self.dir / name, data, self.root)


#: A stream of the D435i as a BOP sensor and the modality it carries.
SENSORS = {
    "color": ("color", "rgb"),
    "ir1": ("ir1", "gray"),
    "ir2": ("ir2", "gray"),
    "depth": ("stereo", "depth"),
}


def _bbox(mask: np.ndarray, offset: int = 0) -> list[int]:
    """(x, y, width, height) of a mask's pixels as bop_toolkit's ``calc_2d_bbox`` gives
    it: the width is ``x_max - x_min`` (a one-pixel mask is 0 wide), not clipped to
    the image; ``offset`` the margin of a mask larger than the image; -1s for an
    empty mask."""
    ys, xs = np.nonzero(mask)
    if not len(xs):
        return [-1, -1, -1, -1]
    x0, y0 = int(xs.min()) - offset, int(ys.min()) - offset
    return [x0, y0, int(xs.max()) - offset - x0, int(ys.max()) - offset - y0]


class BopDatasetWriter:
    """A BOP dataset in bop_toolkit's multi-sensor layout (docs/bop_datasets_format.md):
    ``<split>/<scene:06d>/<modality>_<sensor>/<im:06d>.png``, ``scene_camera_<sensor>.json``,
    ``scene_gt_<sensor>.json``, ``scene_gt_info_<sensor>.json``, ``mask_<sensor>/`` and
    ``mask_visib_<sensor>/<im:06d>_000000.png``, with ``camera_<sensor>.json``,
    ``models/obj_000001.ply`` (the tool in its frame T, mm), ``models_info.json`` and
    ``test_targets_bop19.json`` (of the eval sensor, the first of EVAL_STREAMS) at the
    root. A scene is a configuration; the tool is object 1. ``scene_gt_info`` follows
    calc_gt_info: counts and ``bbox_obj`` over the whole silhouette, beyond the image
    too; boxes as ``calc_2d_bbox`` gives them."""

    def __init__(self, root: Path, rig, streams: tuple[str, ...], depth_scale_m: float,
                 split: str = "test") -> None:  # fmt: skip
        from twin.sim.tool_mesh import ToolMasks

        self.root, self.rig, self.split = Path(root), rig, split
        self.streams = streams
        self.depth_scale_mm = depth_scale_m * 1000.0
        self.masks = ToolMasks(rig, streams)
        self.mesh = self.masks.mesh
        self._scene: dict | None = None
        self.eval_stream = next(s for s in EVAL_STREAMS if s in streams)
        self.targets: list[dict] = []  # test_targets_bop19.json, as the toolkit lists them
        self._write_models()
        for s in streams:
            intr = rig.intrinsics[s]
            camera = {"cx": intr.cx, "cy": intr.cy, "fx": intr.fx, "fy": intr.fy,
                      "width": intr.width, "height": intr.height,
                      "depth_scale": self.depth_scale_mm}  # fmt: skip
            write_json(self.root / f"camera_{SENSORS[s][0]}.json", camera,
                       self.root)  # fmt: skip

    def _write_models(self) -> None:
        models = self.root / "models"
        models.mkdir(parents=True, exist_ok=True)
        mesh = self.mesh.copy()
        mesh.apply_scale(1000.0)  # BOP models are in mm
        write_bytes(models / f"obj_{TOOL_OBJ_ID:06d}.ply", _ascii_ply(mesh), self.root)
        lo, hi = mesh.bounds
        hull = mesh.convex_hull.vertices
        diameter = float(np.max(np.linalg.norm(hull[:, None] - hull[None], axis=2)))
        info = {str(TOOL_OBJ_ID): {"diameter": diameter,
                                   "min_x": lo[0], "min_y": lo[1], "min_z": lo[2],
                                   "size_x": hi[0] - lo[0], "size_y": hi[1] - lo[1],
                                   "size_z": hi[2] - lo[2]}}  # fmt: skip
        text = json.dumps(info, indent=1, default=float)
        write_text(models / "models_info.json", text, self.root)

    def begin_scene(self, scene_id: int, config: str) -> None:
        self.close_scene()
        folder = self.root / self.split / f"{scene_id:06d}"
        self._scene = {"dir": folder, "id": scene_id, "config": config, "camera": {}, "gt": {},
                       "info": {}}  # fmt: skip
        for s in self.streams:
            sensor, modality = SENSORS[s]
            for sub in (f"{modality}_{sensor}", f"mask_{sensor}", f"mask_visib_{sensor}"):
                (folder / sub).mkdir(parents=True, exist_ok=True)
            for table in ("camera", "gt", "info"):
                self._scene[table][sensor] = {}

    def add(self, image_id: int, frames, timestamp: float) -> None:
        """The frameset's images, masks and records under ``image_id`` of the scene."""
        rig, scene = self.rig, self._scene
        folder = scene["dir"]
        depth_valid = None
        if "depth" in self.streams:
            depth_valid = frames.image("depth") > 0
        for s in self.streams:
            sensor, modality = SENSORS[s]
            image = frames.image(s)
            if image.ndim == 3:
                image = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
            _png(folder / f"{modality}_{sensor}" / f"{image_id:06d}.png", image, self.root)
            gt = rig.ground_truth(s)
            intr = rig.intrinsics[s]
            visib = self.masks.visible(s)
            # the whole silhouette, the part beyond the image too (calc_gt_info renders
            # on a canvas three times the image's size): px_count_all and bbox_obj
            margin = max(intr.width, intr.height)
            whole = self.masks.full(s, gt.T_L_T, margin)
            inside = (slice(margin, margin + intr.height), slice(margin, margin + intr.width))
            whole[inside] |= visib
            full = whole[inside]
            name = f"{image_id:06d}_{0:06d}.png"
            _png(folder / f"mask_{sensor}" / name, full.astype(np.uint8) * 255, self.root, [])
            _png(folder / f"mask_visib_{sensor}" / name, visib.astype(np.uint8) * 255, self.root,
                 [])  # fmt: skip
            key = str(image_id)
            T_L_W = gt.T_L_W  # the world frame W (the paper's world triplet)
            scene["camera"][sensor][key] = {
                "cam_K": intr.K.reshape(-1).tolist(),
                "depth_scale": self.depth_scale_mm,
                "cam_R_w2c": np.round(T_L_W[:3, :3], 12).reshape(-1).tolist(),
                "cam_t_w2c": _mm(T_L_W[:3, 3]),
                "timestamp": timestamp,
                "config": scene["config"],
            }
            scene["gt"][sensor][key] = [{
                "obj_id": TOOL_OBJ_ID,
                "cam_R_m2c": np.round(gt.T_L_T[:3, :3], 12).reshape(-1).tolist(),
                "cam_t_m2c": _mm(gt.T_L_T[:3, 3]),
            }]  # fmt: skip
            n_all, n_visib = int(whole.sum()), int(visib.sum())
            fract = n_visib / n_all if n_all else 0.0
            valid = depth_valid if s == "depth" else None
            seen = n_visib > 0  # calc_gt_info gives a tool it cannot see no box at all
            scene["info"][sensor][key] = [{
                "bbox_obj": _bbox(whole, margin) if seen else [-1] * 4,
                "bbox_visib": _bbox(visib),
                "px_count_all": n_all, "px_count_visib": n_visib,
                "px_count_valid": int((visib & valid).sum()) if valid is not None else n_visib,
                "visib_fract": fract,
            }]  # fmt: skip
            if s == self.eval_stream and fract >= MIN_VISIB_FRACT:
                self.targets.append({"scene_id": scene["id"], "im_id": image_id,
                                     "obj_id": TOOL_OBJ_ID, "inst_count": 1})  # fmt: skip

    def close_scene(self) -> None:
        """Write the open scene's JSON files (also after an interruption)."""
        scene, self._scene = self._scene, None
        if scene is None:
            return
        for sensor in scene["camera"]:
            for table, name in (("camera", "scene_camera"), ("gt", "scene_gt"),
                                ("info", "scene_gt_info")):  # fmt: skip
                path = scene["dir"] / f"{name}_{sensor}.json"
                write_json(path, scene[table][sensor], self.root)

    def close(self, provenance: dict) -> None:
        self.close_scene()
        self.masks.close()
        sensors = {
            SENSORS[s][0]: {"stream": s, "modalities": [SENSORS[s][1]]} for s in self.streams
        }
        write_json(self.root / "test_targets_bop19.json", self.targets,
                   self.root)  # fmt: skip
        sensor, modality = SENSORS[self.eval_stream]
        info = {**provenance, "split": self.split, "sensors": sensors,
                "eval_sensor": sensor, "eval_modality": modality, "objects": {
            str(TOOL_OBJ_ID): {"name": self.rig.tool.name,
                               "model": f"models/obj_{TOOL_OBJ_ID:06d}.ply",
                               "frame": "the tool frame T (tool.toml), mm"}},
                "units": "mm (models, translations); depth PNG x depth_scale = mm"}  # fmt: skip
        write_json(self.root / "dataset_info.json", info, self.root)


def _ascii_ply(mesh) -> bytes:
    """An ASCII PLY with vertex normals (what BOP's models are; bop_toolkit's load_ply)."""
    v, n, f = mesh.vertices, mesh.vertex_normals, mesh.faces
    head = [
        "ply",
        "format ascii 1.0",
        "comment the tool, mm, in its frame T (twin)",
        f"element vertex {len(v)}",
        *(f"property float {a}" for a in ("x", "y", "z", "nx", "ny", "nz")),
        f"element face {len(f)}",
        "property list uchar int vertex_indices",
        "end_header",
    ]
    rows = [" ".join(f"{x:.6f}" for x in (*p, *q)) for p, q in zip(v, n, strict=True)]
    rows += [f"3 {a} {b} {c}" for a, b, c in f]
    return ("\n".join(head + rows) + "\n").encode()
