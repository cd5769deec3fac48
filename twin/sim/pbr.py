"""A physically based renderer of the rig's colour and IR streams (Mitsuba 3: path
tracing, on the CPU through Dr.Jit's LLVM backend or on a GPU through CUDA).

Its scene is the compiled MJCF (``twin/sim/scene_graph.py``: the geoms MuJoCo draws,
with their sizes and textures), the parts' materials of ``models/rig/materials.toml``
and the lab's light of ``models/rig/lighting.toml`` (ceiling panels, the room's
ambient light, an operating lamp when asked for); each frame's poses come from
MuJoCo's state, so the ground truth is the same object whichever renderer draws the
frames. What it returns stands where MuJoCo's render stands in ``SimCamera``: the
light a stream collects, 8 bit, before the imager's noise, the projector's dots and
the lens. Radiance is in photometric units (cd/m^2 in the visible; the same scale,
relative, at 850 nm).

The colour stream is exposed so that a white matte surface under the bench's
illuminance gives ``WHITE_DN`` (sRGB-encoded, as the camera's YUY2 is); the IR
streams so that one under the lab's near-infrared light gives ``IR_AMBIENT`` of it,
the level MuJoCo's infrared look uses; a lit LED saturates, as it does there.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from twin.errors import TwinError
from twin.paths import models_dir
from twin.render_settings import RenderSettings
from twin.sim.compose import IR_BRIGHT
from twin.sim.exposure import IR_AMBIENT
from twin.sim.scene_graph import Shape, pose, shapes

#: The colour of a white matte surface under the exposure's illuminance (8 bit, sRGB).
WHITE_DN = 235.0
#: Its linear signal, in units of the pixel's saturation.
WHITE_LINEAR = float(((WHITE_DN / 255.0 + 0.055) / 1.055) ** 2.4)
#: Where Debian and Ubuntu put the LLVM Dr.Jit's CPU backend needs (15 is too old:
#: "Cannot select ... fminimum"), newest first.
LLVM_LIBRARIES = tuple(
    f"/usr/lib/{arch}-linux-gnu/libLLVM-{v}.so"
    for v in (20, 19, 18, 17, 16)
    for arch in ("x86_64", "aarch64")
)


class PbrUnavailable(TwinError):
    """The physically based renderer cannot run here (Mitsuba or LLVM missing)."""


@cache
def mitsuba():
    """Mitsuba with its variant set: CUDA where a GPU is, else the LLVM CPU backend."""
    if "DRJIT_LIBLLVM_PATH" not in os.environ:
        found = next((p for p in LLVM_LIBRARIES if Path(p).is_file()), None)
        if found:
            os.environ["DRJIT_LIBLLVM_PATH"] = found
    try:
        import mitsuba as mi
    except ImportError:
        raise PbrUnavailable(
            '[render] engine = "pbr" needs Mitsuba 3: pip install ".[pbr]"'
        ) from None
    for variant in ("cuda_ad_rgb", "llvm_ad_rgb"):
        if variant not in mi.variants():
            continue
        try:
            mi.set_variant(variant)
            mi.ScalarTransform4f()  # the backend loads here
            import drjit as dr

            dr.zeros(mi.Float, 1)
            return mi
        except Exception:  # noqa: BLE001  (no GPU, or an LLVM it cannot use: the next)
            continue
    raise PbrUnavailable(
        "Mitsuba found no backend: install LLVM 16 or newer (Debian: libllvm19) or set "
        "DRJIT_LIBLLVM_PATH to its libLLVM.so"
    )


def pbr_info(settings: RenderSettings) -> dict[str, str]:
    """The path tracer a run's frames come from: Mitsuba's version and variant, the
    LLVM it runs on (the CPU's backend), the denoiser's version."""
    mi = mitsuba()
    info = {"mitsuba": mi.__version__, "variant": mi.variant()}
    if mi.variant().startswith("llvm"):
        info["llvm"] = os.environ.get("DRJIT_LIBLLVM_PATH", "")
    if settings.denoise:
        info["oidn"] = str(getattr(denoiser(), "oidn_version", ""))
    return info


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    c = np.asarray(c, float)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def linear_to_srgb(c: np.ndarray) -> np.ndarray:
    c = np.clip(np.asarray(c, np.float32), 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)


def _cie_xyz(nm: np.ndarray) -> np.ndarray:
    """CIE 1931 colour matching functions, the multi-lobe fit of Wyman, Sloan and
    Shirley (JCGT 2(2), 2013)."""

    def g(x, mu, s1, s2):
        return np.exp(-0.5 * ((x - mu) / np.where(x < mu, s1, s2)) ** 2)

    x = 1.056 * g(nm, 599.8, 37.9, 31.0) + 0.362 * g(nm, 442.0, 16.0, 26.7) \
        - 0.065 * g(nm, 501.1, 20.4, 26.2)  # fmt: skip
    y = 0.821 * g(nm, 568.8, 46.9, 40.5) + 0.286 * g(nm, 530.9, 16.3, 31.1)
    z = 1.217 * g(nm, 437.0, 11.8, 36.0) + 0.681 * g(nm, 459.0, 26.0, 13.8)
    return np.stack([x, y, z], axis=-1)


@cache
def blackbody_rgb(kelvin: float) -> tuple[float, float, float]:
    """A black body's colour at ``kelvin`` as linear sRGB, luminance 1 (Planck's law
    through the CIE 1931 observer; sRGB's D65 primaries, IEC 61966-2-1)."""
    nm = np.arange(380.0, 781.0, 1.0)
    lam = nm * 1e-9
    planck = 1.0 / (lam**5 * (np.exp(1.4388e-2 / (lam * kelvin)) - 1.0))
    xyz = (planck[:, None] * _cie_xyz(nm)).sum(axis=0)
    xyz /= xyz[1]
    m = np.array([[3.2406, -1.5372, -0.4986], [-0.9689, 1.8758, 0.0415],
                  [0.0557, -0.2040, 1.0570]])  # fmt: skip
    rgb = np.clip(m @ xyz, 0.0, None)
    rgb /= 0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2]
    return tuple(float(v) for v in rgb)


@cache
def materials() -> dict[str, dict]:
    """models/rig/materials.toml: each part's BSDF and reflectance at 850 nm."""
    with open(models_dir() / "rig" / "materials.toml", "rb") as f:
        return tomllib.load(f)


@cache
def lighting() -> dict:
    """models/rig/lighting.toml: the lab's ceiling panels, its ambient light, the lamp."""
    with open(models_dir() / "rig" / "lighting.toml", "rb") as f:
        return tomllib.load(f)


def material_of(name: str, glossy_target: bool = False) -> dict:
    """A part's entry by its MJCF material's name (a ``tool/`` or ``camera/`` prefix,
    or a numbered glow, left off); the default entry for one not listed."""
    table = materials()
    base = name.rsplit("/", 1)[-1]
    if base == "image_target" and glossy_target:
        base = "image_target_glossy"
    return {**table["default"], **table.get(base, {})}


@dataclass(frozen=True)
class Look:
    """A stream's band: the visible (colour, RGB) or 850 nm (IR, grey)."""

    infrared: bool


def _transform(mi, T: np.ndarray):
    return mi.ScalarTransform4f(np.asarray(T, float).tolist())


def _rect_faces(size: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """The six faces of a box (half extents ``size``) as (name, pose of a unit
    rectangle [-1, 1]^2, normal +z, in the box's frame)."""
    sx, sy, sz = size
    faces = []
    for axis, sign in ((2, 1), (2, -1), (0, 1), (0, -1), (1, 1), (1, -1)):
        R = np.eye(3)
        if axis == 2 and sign < 0:
            R = np.diag([1.0, -1.0, -1.0])
        elif axis == 0:
            R = np.array([[0, 0, sign], [0, 1, 0], [-sign, 0, 0]], float)
        elif axis == 1:
            R = np.array([[1, 0, 0], [0, 0, sign], [0, -sign, 0]], float)
        half = {2: (sx, sy), 0: (sz, sy), 1: (sx, sz)}[axis]
        T = np.eye(4)
        T[:3, :3] = R @ np.diag([half[0], half[1], 1.0])
        T[:3, 3] = R[:, 2] * size[axis]
        faces.append((f"{'xyz'[axis]}{'+' if sign > 0 else '-'}", T))
    return faces


class PbrScene:
    """One look of the rig (visible or 850 nm) as a Mitsuba scene with a sensor per
    stream; ``render`` moves every part to the rig's state and renders a stream."""

    def __init__(self, rig, streams: tuple[str, ...], look: Look, settings: RenderSettings,
                 light_scale: float = 1.0) -> None:  # fmt: skip
        self.mi = mi = mitsuba()
        self.rig, self.streams, self.look, self.settings = rig, streams, look, settings
        self.light_scale = light_scale  # the scene's visible_light or ir_light
        self.parts: list[tuple[str, int, np.ndarray]] = []  # (key, geom, pose in the geom)
        self.meshes: list[tuple[str, int, np.ndarray]] = []  # (key, geom, its vertices)
        light = lighting()
        self.exposure = self._exposure(light)
        #: the lab light's colour the camera's white balance takes for white
        self._white = np.ones(3, np.float32) if look.infrared else np.array(
            blackbody_rgb(light["lab"]["colour_temperature_k"]), np.float32)  # fmt: skip
        integrator = {"type": "path", "max_depth": settings.bounces + 1}
        scene: dict = {"type": "scene", "integrator": integrator}
        groups = (0, 1, 2) + ((4,) if look.infrared else ())  # the glows of an LED as built
        self.shapes = shapes(rig.model, groups)
        glows = {s.geom for s in self.shapes if s.material.split("/")[-1].startswith("glow")}
        #: the geoms that shine at 850 nm: each LED's glow (its whole diffuser on a rig
        #: without glows) and the scene's IR-bright distractors, as in MuJoCo's look
        self.emitters: list[int] = []
        for s in self.shapes:
            base = s.material.rsplit("/", 1)[-1]
            if look.infrared and glows and base == "led_diffuser":
                continue  # a clear lens over its glowing die, as MuJoCo's infrared look
            glow = look.infrared and (
                s.geom in glows or (not glows and base == "led_diffuser") or base == IR_BRIGHT
            )
            if glow:
                self.emitters.append(s.geom)
            self._add(scene, s, glow)
        self._lights(scene, light)
        for stream in streams:
            scene[f"sensor_{stream}"] = self._sensor(stream)
        # not optimised: merging the parts that share a material into one mesh would
        # leave them nothing to move
        self.scene = mi.load_dict(scene, optimize=False)
        self.params = mi.traverse(self.scene)
        self._sensors = {s: i for i, s in enumerate(streams)}
        names = [sensor.id() for sensor in self.scene.sensors()]
        self._sensors = {s: names.index(f"sensor_{s}") for s in streams}

    # -- building ------------------------------------------------------------

    def _reflectance(self, s: Shape, entry: dict):
        mi = self.mi
        if s.texture is not None:
            # MuJoCo's rows run top first, a Mitsuba bitmap's v up the face
            image = srgb_to_linear(s.texture[::-1] / 255.0)
            if self.look.infrared:  # paper where it is white, the ink's 850 nm where dark
                lum = image @ np.array([0.2126, 0.7152, 0.0722])
                ink = entry.get("nir_ink", entry["nir"])
                image = (ink + (entry["nir"] - ink) * lum / max(lum.max(), 1e-6))[..., None]
                image = np.repeat(image, 3, axis=2)
            return {"type": "bitmap", "bitmap": mi.Bitmap(image.astype(np.float32)),
                    "raw": True, "filter_type": "bilinear", "wrap_mode": "clamp"}  # fmt: skip
        if self.look.infrared:
            return {"type": "rgb", "value": [float(entry["nir"])] * 3}
        return {"type": "rgb", "value": srgb_to_linear(s.rgba[:3]).tolist()}

    def _bsdf(self, s: Shape) -> dict:
        entry = material_of(s.material, self.settings.glossy_target)
        kind = entry["bsdf"]
        reflect = self._reflectance(s, entry)
        if kind == "roughplastic":
            return {"type": "roughplastic", "distribution": "ggx", "alpha": entry["alpha"],
                    "int_ior": entry["ior"], "diffuse_reflectance": reflect}  # fmt: skip
        if kind == "roughconductor":
            eta, k = ([entry["eta_nir"]] * 3, [entry["k_nir"]] * 3) if self.look.infrared \
                else (entry["eta"], entry["k"])  # fmt: skip
            return {
                "type": "roughconductor", "distribution": "ggx", "alpha": entry["alpha"],
                "eta": {"type": "rgb", "value": eta}, "k": {"type": "rgb", "value": k},
            }  # fmt: skip
        return {"type": "diffuse", "reflectance": reflect}

    def _add(self, scene: dict, s: Shape, glow: bool) -> None:
        mi = self.mi
        bsdf = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.0] * 3}} if glow \
            else self._bsdf(s)  # fmt: skip
        emitter = {"type": "area", "radiance": {"type": "rgb", "value": [0.0] * 3}} if glow \
            else None  # fmt: skip
        pieces: list[tuple[str, dict, np.ndarray]] = []
        r = s.size
        if s.kind == "sphere":
            pieces.append(("", {"type": "sphere"}, np.diag([r[0], r[0], r[0], 1.0])))
        elif s.kind == "box":
            for face, T in _rect_faces(r):
                textured = s.texture is not None and face == "z+"
                shape = {"type": "rectangle"}
                if s.texture is not None and not textured:
                    shape["bsdf"] = {"type": "diffuse",
                                     "reflectance": self._reflectance(
                                         Shape(s.geom, s.name, s.kind, s.size, s.material,
                                               s.rgba), material_of(s.material))}  # fmt: skip
                pieces.append((f"_{face}", shape, T))
        elif s.kind in ("cylinder", "capsule"):
            radius, half = r[0], r[1]
            T = np.diag([radius, radius, 2 * half, 1.0])
            T[2, 3] = -half
            pieces.append(("_side", {"type": "cylinder"}, T))
            for end, z in (("_top", half), ("_bottom", -half)):
                if s.kind == "capsule":
                    C = np.diag([radius, radius, radius, 1.0])
                    C[2, 3] = z
                    pieces.append((end, {"type": "sphere"}, C))
                else:
                    D = np.diag([radius, radius, 1.0, 1.0]) if z > 0 else \
                        np.diag([radius, -radius, -1.0, 1.0])  # fmt: skip
                    D[2, 3] = z
                    pieces.append((end, {"type": "disk"}, D))
        elif s.kind == "plane":
            sx = r[0] if r[0] > 0 else 10.0
            sy = r[1] if r[1] > 0 else 10.0
            pieces.append(("", {"type": "rectangle"}, np.diag([sx, sy, 1.0, 1.0])))
        elif s.kind == "ellipsoid":
            pieces.append(("", {"type": "sphere"}, np.diag([*r[:3], 1.0])))
        elif s.kind == "mesh":  # posed by moving its vertices (a mesh has no to_world)
            vertices, faces, _ = s.mesh
            mesh = mi.Mesh(f"g{s.geom}", len(vertices), len(faces),
                           props=mi.Properties())  # fmt: skip
            params = mi.traverse(mesh)
            params["vertex_positions"] = mi.Float(self._world(vertices, s.geom).ravel())
            params["faces"] = mi.UInt32(np.asarray(faces, np.uint32).ravel())
            params.update()
            mesh.set_bsdf(mi.load_dict(bsdf))
            scene[f"g{s.geom}"] = mesh
            self.meshes.append((f"g{s.geom}", s.geom, np.asarray(vertices, float)))
        T_M = pose(self.rig.data, s.geom)
        for suffix, shape, local in pieces:
            key = f"g{s.geom}{suffix}".replace("+", "p").replace("-", "m")
            shape.setdefault("bsdf", bsdf)
            shape["to_world"] = _transform(mi, T_M @ local)
            if emitter is not None:
                shape["emitter"] = emitter
            scene[key] = shape
            self.parts.append((key, s.geom, local))

    def _world(self, vertices: np.ndarray, geom: int) -> np.ndarray:
        T = pose(self.rig.data, geom)
        return (np.asarray(vertices, float) @ T[:3, :3].T + T[:3, 3]).astype(np.float32)

    def _exposure(self, light: dict) -> float:
        """Radiance (cd/m^2) that the camera's exposure maps to ``WHITE_DN``: a white
        matte surface's under the exposure's illuminance (the bench's in the
        visible; the lab's near-infrared light, at MuJoCo's IR level, at 850 nm)."""
        lab = light["lab"]
        if not self.look.infrared:
            lux = self.settings.exposure_lux or lab["illuminance_lux"] + lab["ambient_lux"]
            return lux / math.pi
        nir = (lab["illuminance_lux"] + lab["ambient_lux"]) * lab["nir_fraction"]
        return nir / math.pi / IR_AMBIENT

    def _lights(self, scene: dict, light: dict) -> None:
        """The ceiling panels (area lights), the room's ambient light (a constant
        environment) and the operating lamp (a spot light) when switched on."""
        lab, ir = light["lab"], self.look.infrared
        colour = np.array([1.0, 1.0, 1.0]) if ir else np.array(
            blackbody_rgb(lab["colour_temperature_k"]))  # fmt: skip
        band = (lab["nir_fraction"] if ir else 1.0) * self.light_scale
        panels = light["ceiling"]
        # a Lambertian panel of radiance L at height h lights the point below it with
        # E = L * pi * sin^2(its half angle), summed over the panels: L from E
        x0, y0 = np.mean([p["centre"][:2] for p in panels], axis=0)
        solid = 0.0
        for p in panels:
            d = np.array(p["centre"]) - np.array([x0, y0, 0.0])
            dist = float(np.linalg.norm(d))
            area = p["size"][0] * p["size"][1]
            solid += area * (d[2] / dist) ** 2 / dist**2  # cos at the bench, cos at the panel
        L = lab["illuminance_lux"] / solid
        for i, p in enumerate(panels):
            T = np.diag([p["size"][0] / 2, p["size"][1] / 2, 1.0, 1.0])
            T[:3, :3] = T[:3, :3] @ np.diag([1.0, -1.0, -1.0])  # facing down
            T[:3, 3] = p["centre"]
            scene[f"ceiling{i}"] = {
                "type": "rectangle", "to_world": _transform(self.mi, T),
                "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.8] * 3}},
                "emitter": {"type": "area", "radiance": {"type": "rgb",
                                                         "value": (L * band * colour).tolist()}},
            }  # fmt: skip
        room = lab["ambient_lux"] / math.pi * band * colour
        scene["room"] = {"type": "constant", "radiance": {"type": "rgb", "value": room.tolist()}}
        if self.settings.or_lamp:
            lamp = light["or_lamp"]
            lamp_colour = np.ones(3) if ir else np.array(
                blackbody_rgb(lamp["colour_temperature_k"]))  # fmt: skip
            pos, target = np.array(lamp["position"]), np.array(lamp["target"])
            dist = float(np.linalg.norm(target - pos))
            # d10: the light falls to 10 % at half the field's diameter
            angle = math.degrees(math.atan(lamp["field_diameter_m"] / 2 / dist))
            intensity = lamp["central_illuminance_lux"] * dist**2  # cd, on its axis
            scene["or_lamp"] = {
                "type": "spot", "cutoff_angle": 2 * angle, "beam_width": angle / 2,
                "to_world": self.mi.ScalarTransform4f().look_at(
                    origin=pos.tolist(), target=target.tolist(), up=[0, 1, 0]),
                "intensity": {"type": "rgb", "value": (
                    intensity * (lamp["nir_fraction"] if ir else 1.0) * self.light_scale
                    * lamp_colour).tolist()},
            }  # fmt: skip

    def _sensor(self, stream: str) -> dict:
        """A pinhole of the stream's true intrinsics (square pixels) at its optical
        frame: OpenCV's (x right, y down) is Mitsuba's camera turned about its view."""
        intr = self.rig.render_intrinsics[stream]
        if abs(intr.fx - intr.fy) > 1e-6 * intr.fx:
            raise PbrUnavailable(f"{stream}: fx {intr.fx} != fy {intr.fy}: the physically "
                                 "based renderer's pinhole has square pixels")  # fmt: skip
        W, H = intr.width, intr.height
        return {
            "type": "perspective",
            "fov": math.degrees(2 * math.atan(W / (2 * intr.fx))),
            "fov_axis": "x",
            "principal_point_offset_x": ((W - 1) / 2 - intr.cx) / W,
            "principal_point_offset_y": ((H - 1) / 2 - intr.cy) / H,
            "near_clip": 0.01,
            "far_clip": 20.0,
            "to_world": _transform(self.mi, self._optical(stream)),
            "film": {
                "type": "hdrfilm",
                "width": W,
                "height": H,
                "rfilter": {"type": "box"},
                "pixel_format": "rgb",
            },  # fmt: skip
            "sampler": {"type": "stratified", "sample_count": self.settings.samples},
        }

    def _optical(self, stream: str) -> np.ndarray:
        return self.rig.T_M_camera(stream) @ np.diag([-1.0, -1.0, 1.0, 1.0])

    # -- rendering -------------------------------------------------------------

    def pose(self) -> None:
        """Every part and sensor where the rig's state puts it."""
        params, mi = self.params, self.mi
        for key, geom, local in self.parts:
            params[f"{key}.to_world"] = _transform(mi, pose(self.rig.data, geom) @ local)
        for key, geom, vertices in self.meshes:
            params[f"{key}.vertex_positions"] = mi.Float(self._world(vertices, geom).ravel())
        for stream in self.streams:
            params[f"sensor_{stream}.to_world"] = _transform(mi, self._optical(stream))
        params.update()

    def light_emitters(self, level: dict[int, float]) -> None:
        """Each glowing geom's light, in units of the imager's saturation (1: a white
        pixel; a lit LED's is its overexposure times its radiation pattern there)."""
        params = self.params
        full = self.exposure * 255.0 / WHITE_DN  # the 850 nm radiance that saturates a pixel
        for key, geom, _ in self.parts:
            value = level.get(geom)
            if value is not None:
                params[f"{key}.emitter.radiance.value"] = [float(value) * full] * 3
        params.update()

    def geom_ids(self, stream: str) -> np.ndarray:
        """The geom each pixel of ``stream`` sees through its centre (H, W int, -1
        where none): the silhouettes the path tracer draws, for checking them."""
        mi = self.mi
        import drjit as dr

        spec = self._sensor(stream)
        spec["sampler"] = {"type": "stratified", "sample_count": 1, "jitter": False}
        spec["film"]["rfilter"] = {"type": "box"}
        sensor = mi.load_dict(spec)
        aov = mi.load_dict({"type": "aov", "aovs": "index:shape_index"})
        index = np.array(mi.render(self.scene, sensor=sensor, integrator=aov, spp=1))[..., -1]
        geom_of = {p[0]: p[1] for p in self.parts} | {m[0]: m[1] for m in self.meshes}
        lookup = np.full(int(index.max()) + 2, -1, int)
        for shape in self.scene.shapes():
            registry = int(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(shape))[0])
            if registry < lookup.size and shape.id() in geom_of:
                lookup[registry] = geom_of[shape.id()]
        ids = lookup[np.rint(index).astype(int)]
        # the sky's index is 0, the first shape's too: a pixel whose ray left the scene
        # has no hit distance
        dist = mi.load_dict({"type": "aov", "aovs": "t:depth"})
        t = np.array(mi.render(self.scene, sensor=sensor, integrator=dist, spp=1))[..., -1]
        ids[t <= 0] = -1
        return ids

    def radiance(self, stream: str, seed: int) -> np.ndarray:
        """The stream's radiance (H, W, 3, float32: cd/m^2, or its 850 nm scale) at the
        rig's current state, path traced with the sampler's ``seed``."""
        image = self.mi.render(self.scene, sensor=self._sensors[stream], seed=seed,
                               spp=self.settings.samples)  # fmt: skip
        return np.array(image, dtype=np.float32)

    def exposed(self, radiance: np.ndarray) -> np.ndarray:
        """The imager's linear signal in units of its saturation (0..1, clipped as the
        pixel saturates): colour white-balanced to the lab's light (the colour
        sensor's auto white balance, on by default)."""
        if self.look.infrared:
            signal = radiance * (WHITE_DN / 255.0) / self.exposure
        else:
            signal = radiance * (WHITE_LINEAR / self.exposure) / self._white
        return np.clip(signal, 0.0, 1.0, out=signal)

    def render(self, stream: str, seed: int) -> np.ndarray:
        """The stream's 8-bit light: sRGB-encoded RGB for colour (as its YUY2 is),
        linear grey at 850 nm (the IR imager's); denoised when the settings ask."""
        signal = self.exposed(self.radiance(stream, seed))
        if self.settings.denoise:
            signal = denoise(signal)
        if self.look.infrared:
            signal = signal.mean(axis=2)
        else:
            signal = linear_to_srgb(signal)
        return np.clip(np.rint(signal * 255.0), 0, 255).astype(np.uint8)


@cache
def denoiser():
    """Intel Open Image Denoise's Python binding (PbrUnavailable without it)."""
    try:
        import oidn
    except (ImportError, OSError) as e:
        raise PbrUnavailable(f"[render] denoise needs Intel Open Image Denoise ({e}): pip "
                             'install ".[pbr]" (and Debian\'s libtbb12), or denoise = false'
                             ) from None  # fmt: skip
    return oidn


def denoise(image: np.ndarray) -> np.ndarray:
    """Intel Open Image Denoise's filter over a noisy render: a linear RGB signal in
    0..1 (the Python binding sets no HDR flag: its input is what a pixel holds)."""
    oidn = denoiser()
    h, w, _ = image.shape
    device = oidn.NewDevice()
    oidn.CommitDevice(device)
    flt = oidn.NewFilter(device, "RT")
    src = np.ascontiguousarray(image, np.float32)
    dst = np.zeros_like(src)
    oidn.SetSharedFilterImage(flt, "color", src, oidn.FORMAT_FLOAT3, w, h)
    oidn.SetSharedFilterImage(flt, "output", dst, oidn.FORMAT_FLOAT3, w, h)
    oidn.CommitFilter(flt)
    oidn.ExecuteFilter(flt)
    oidn.ReleaseFilter(flt)
    oidn.ReleaseDevice(device)
    return dst
