"""The simulated D435i: renders the rig's streams with MuJoCo (the `Camera`
protocol), or its colour and IR light with the physically based renderer
(``twin/sim/pbr_light.py``) when a scenario asks for it.

- ``color``: RGB8 under visible lighting; the LEDs are unlit diffusers.
- ``ir1``/``ir2``: Y8 under dim near-infrared ambient light; the LEDs are
  emissive (saturated) and, with the emitter on, the projector's dots are
  drawn (twin/sim/projector.py).
- ``depth``: Z16 in ir1's frame (depth mode intrinsics), from MuJoCo's metric
  depth through the D435i error model (twin/sim/sensor.py).

Frames fall on the device clock's grid, ``k / fps`` seconds; reading a frame
advances the rig's physics to that time.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import cv2
import mujoco
import numpy as np

from twin.camera_spec import MODE_KIND
from twin.interfaces import STREAMS, CameraContext, FrameSet, GroundTruth, Intrinsics
from twin.realism import LedErrors
from twin.sensor_model import SensorModel
from twin.sim.as_built import GLOW_GROUP, GLOW_PREFIX
from twin.sim.compose import CAMERA_PREFIX, IR_BRIGHT, TOOL_PREFIX
from twin.sim.exposure import (
    IR_AMBIENT,
    GlobalExposure,
    RollingExposure,
    color_start,
    subframe_count,
    to_uint8,
)
from twin.sim.optics import StreamOptics
from twin.sim.pbr_light import PbrLight
from twin.sim.projector import DotProjector
from twin.sim.rig import SimRig
from twin.sim.sensor import (
    Bloom,
    DepthGeometry,
    ImageNoiser,
    d4_noise,
    depth_geometry,
    depth_model,
    fb_over,
    z16,
)
from twin.sim.stereo_matcher import matched_depth, to_mode
from twin.transforms import apply, invert

#: A scene whose every pose moved less than this since a stream was last rendered
#: (m, and rotation entries: 1 nm, 1 nrad) is not rendered again: the move is
#: below the renderer's float32 resolution of the rig (~30 nm at 0.5 m), and an
#: arm that has settled (twin/sim/rig.py ``SETTLED``) moves by less from its
#: first frame (paper-v1's and quick-v1's frames.csv were checked unchanged by it).
STILL = 1e-9
#: Depth unit used when the quantisation effect is off (a D435i setting).
FINE_DEPTH_UNIT = 0.0001
#: Multisampling per stream.  A pixel integrates light over its area; 8
#: samples give the IR blobs the sub-pixel edges that the LED trackers
#: measure (at 40 instead of 100 frames/s).  Colour stays single-sampled for
#: speed; depth must be (its values are not averaged across edges).
MULTISAMPLES = {"color": 0, "ir1": 8, "ir2": 8, "depth": 0}


class _InfraredLook:
    """Near-infrared lighting and lit LEDs, swapped into the model for one render.

    The model's own (visible) values are restored on exit, so other cameras
    on the same model never see the swap.
    """

    def __init__(
        self, model: mujoco.MjModel, pattern: LedErrors | None = None, ambient: float = IR_AMBIENT
    ) -> None:
        self.model, self.pattern = model, pattern
        self._light = _Lighting(model, ambient, specular=False)
        names = [
            mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_MATERIAL, i) or ""
            for i in range(model.nmat)
        ]
        # A rig as built has a glow per LED around its die (twin/sim/as_built.py): it,
        # not the whole diffuser, is what lights up.
        glows = [i for i, n in enumerate(names) if n.startswith(TOOL_PREFIX + GLOW_PREFIX)]
        self.glows = np.array(glows, int)
        self.glow_geoms = np.array(
            [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, names[i]) for i in glows], int
        )
        diffusers = np.array([i for i, n in enumerate(names) if n.endswith("led_diffuser")], int)
        # the scene's IR-bright distractors saturate as the LEDs do
        bright = np.array([i for i, n in enumerate(names) if n == IR_BRIGHT], int)
        self.leds = np.concatenate([self.glows if glows else diffusers, bright])
        # with glows the diffusers are clear: the glow is what the imager sees
        self.clear = diffusers if glows else np.zeros(0, int)
        self.option = mujoco.MjvOption()
        self.option.geomgroup[GLOW_GROUP] = 1
        #: The LEDs' light at the last aim, in units of saturation (mean over LEDs).
        self.brightness = pattern.overexposure if pattern is not None else 1.0

    def _off_axis(self, data: mujoco.MjData, T_M_camera: np.ndarray,
                  tool_axis: np.ndarray) -> np.ndarray:  # fmt: skip
        """Each glow's angle off its LED's axis (``tool_axis``, the tool's z in M)
        towards the camera, rad."""
        to_camera = T_M_camera[:3, 3] - data.geom_xpos[self.glow_geoms]
        cos = to_camera @ tool_axis / np.linalg.norm(to_camera, axis=1)
        return np.arccos(np.clip(cos, -1.0, 1.0))

    def aim(self, data: mujoco.MjData, T_M_camera: np.ndarray, tool_axis: np.ndarray) -> None:
        """Dim each glow by the LEDs' radiation pattern towards the camera."""
        if not self.glows.size or self.pattern is None:
            return
        off_axis = self._off_axis(data, T_M_camera, tool_axis)
        level = self.pattern.brightness(off_axis)
        self.model.mat_rgba[self.glows, :3] = level[:, None]
        self.brightness = float(
            np.mean(self.pattern.overexposure * self.pattern.intensity(off_axis))
        )

    def levels(self, data: mujoco.MjData, T_M_camera: np.ndarray,
               tool_axis: np.ndarray) -> dict[int, float]:  # fmt: skip
        """Each glow geom's light towards the camera in units of the imager's
        saturation, not clipped (a physically based render's emitters): its
        overexposure times the radiation pattern; empty when every LED saturates."""
        if not self.glows.size or self.pattern is None:
            return {}
        off_axis = self._off_axis(data, T_M_camera, tool_axis)
        light = self.pattern.overexposure * self.pattern.intensity(off_axis)
        self.brightness = float(np.mean(light))
        return {int(g): float(v) for g, v in zip(self.glow_geoms, light, strict=True)}

    def __enter__(self) -> None:
        m = self.model
        self._light.__enter__()
        self._saved_mat = (m.mat_emission[self.leds].copy(), m.mat_rgba[self.leds].copy())
        self._saved_clear = m.mat_rgba[self.clear].copy()
        m.mat_emission[self.leds] = 1.0
        m.mat_rgba[self.leds] = 1.0  # a lit LED saturates its diffuser
        m.mat_rgba[self.clear, 3] = 0.0

    def __exit__(self, *exc: object) -> None:
        self._light.__exit__(*exc)
        self.model.mat_emission[self.leds], self.model.mat_rgba[self.leds] = self._saved_mat
        self.model.mat_rgba[self.clear] = self._saved_clear


class _Lighting:
    """The scene's lights scaled by ``factor`` for one render (restored on exit); their
    specular part too unless ``specular`` is False."""

    def __init__(self, model: mujoco.MjModel, factor: float, specular: bool = True) -> None:
        self.model, self.factor, self.specular = model, factor, specular

    def _arrays(self) -> tuple[np.ndarray, ...]:
        m = self.model
        arrays = (
            m.light_diffuse,
            m.light_ambient,
            m.vis.headlight.diffuse,
            m.vis.headlight.ambient,
        )
        return arrays + ((m.light_specular,) if self.specular else ())

    def __enter__(self) -> None:
        self._saved = [a.copy() for a in self._arrays()] if self.factor != 1 else []
        for a in self._arrays() if self._saved else ():
            a *= self.factor

    def __exit__(self, *exc: object) -> None:
        for a, saved in zip(self._arrays() if self._saved else (), self._saved, strict=True):
            a[:] = saved


class RendererPool:
    """MuJoCo renderers of one rig kept for its cameras: each unit of a bench run
    makes a new camera on the same rig, and a renderer (its GL context and
    buffers) costs ~50 ms to make.  A renderer draws the same picture whichever
    camera uses it: the scene is rebuilt from the rig's state every render."""

    def __init__(self, rig: SimRig) -> None:
        self.rig = rig
        self._idle: dict[tuple, list[mujoco.Renderer]] = {}
        self._lent: list[tuple[tuple, mujoco.Renderer]] = []

    def borrow(self, width: int, height: int, samples: int, depth: bool) -> mujoco.Renderer:
        key = (width, height, samples, depth)
        idle = self._idle.setdefault(key, [])
        if idle:
            r = idle.pop()
        else:
            quality = self.rig.model.vis.quality
            kept, quality.offsamples = quality.offsamples, samples  # read when made
            try:
                r = mujoco.Renderer(self.rig.model, height=height, width=width)
            finally:
                quality.offsamples = kept
            if depth:
                r.enable_depth_rendering()
        self._lent.append((key, r))
        return r

    def give_back(self, renderer: mujoco.Renderer) -> None:
        for i, (key, r) in enumerate(self._lent):
            if r is renderer:
                del self._lent[i]
                self._idle[key].append(r)
                return

    def close(self) -> None:
        for r in [r for rs in self._idle.values() for r in rs] + [r for _, r in self._lent]:
            r.close()
        self._idle, self._lent = {}, []


@functools.cache
def renderer_info() -> dict[str, str]:
    """The OpenGL device this process renders with, as its driver names it: MuJoCo's
    EGL takes the first device that works (a GPU's driver when one is installed;
    ``MUJOCO_EGL_DEVICE_ID`` picks another), else Mesa's llvmpipe on the CPU."""
    from OpenGL import GL

    context = mujoco.GLContext(1, 1)
    context.make_current()
    try:
        return {
            "renderer": GL.glGetString(GL.GL_RENDERER).decode(),
            "gl_version": GL.glGetString(GL.GL_VERSION).decode(),
        }
    finally:
        context.free()


def _values(intrinsics, stream: str) -> int:
    """How many uint8 values an image of ``stream`` holds (colour has three a pixel)."""
    return intrinsics.width * intrinsics.height * (3 if stream == "color" else 1)


class SimCamera(CameraContext):
    """Renders ``streams`` of the rig's D435i at ``fps`` frames per second
    (its renderers from ``pool`` when one is given, else its own)."""

    def __init__(
        self,
        rig: SimRig,
        streams: Sequence[str] = STREAMS,
        fps: int = 30,
        emitter: bool = False,
        sensor: SensorModel | None = None,
        rng: np.random.Generator | None = None,
        multisamples: dict[str, int] | None = None,
        reuse_still: bool = True,
        pool: RendererPool | None = None,
        pbr: PbrLight | None = None,
        optics: bool = False,
    ) -> None:
        unknown = [s for s in streams if s not in STREAMS]
        if unknown or not streams:
            raise ValueError(f"streams {list(streams)}: expected a non-empty subset of {STREAMS}")
        for s in streams:
            mode = rig.camera_spec.mode(s, (rig.intrinsics[s].width, rig.intrinsics[s].height))
            if fps not in mode.fps:
                raise ValueError(
                    f"fps = {fps} is not offered by {s} at {mode.size[0]}x{mode.size[1]}: "
                    f"expected one of {list(mode.fps)}"
                )
        self.rig, self.streams, self.fps, self.emitter = rig, tuple(streams), fps, emitter
        self.multisamples = {**MULTISAMPLES, **(multisamples or {})}
        self.reuse_still = reuse_still  # False: every frame rendered (what a benchmark times)
        self.sensor = sensor or SensorModel()
        self.rng = rng if rng is not None else np.random.default_rng(0)
        spec = rig.camera_spec
        quantised = self.sensor.depth.quantisation
        self.depth_scale = spec.depth_units if quantised else FINE_DEPTH_UNIT
        # depth from a stereo matcher needs the pair rendered, streamed or not
        self._matched = self.sensor.depth.source == "matcher" and "depth" in self.streams
        pair = ("ir1", "ir2") if self._matched else ()
        self._rendered = tuple(dict.fromkeys(self.streams + pair))  # every stream rendered
        # Each stream draws from a generator of its own, seeded from one draw of the
        # camera's and the stream's fixed place in STREAMS, with a noise bank of its own:
        # a stream's noise is the same whichever other streams the capture renders.
        base = int(self.rng.integers(0, 2**63))
        self._rngs = {s: np.random.default_rng([base, STREAMS.index(s)]) for s in STREAMS}
        self._pbr = pbr  # None: MuJoCo renders the colour and IR light
        self._pbr_rngs = {s: np.random.default_rng([base, STREAMS.index(s), 1]) for s in STREAMS}
        self._noisers = {
            s: ImageNoiser(self.sensor.image, _values(rig.intrinsics[s], s), self._rngs[s])
            for s in self._rendered if s != "depth"
        }  # fmt: skip
        realism = rig.instance.realism if rig.instance is not None else None
        pattern = realism.leds if realism and realism.leds.enabled else None
        self._infrared = _InfraredLook(rig.model, pattern, IR_AMBIENT * rig.scene.ir_light)
        self._visible = _Lighting(rig.model, rig.scene.visible_light)
        camera = realism.camera if realism and realism.camera.enabled else None
        self._color_delay = camera.color_delay_s if camera else 0.0
        motion = realism.motion if realism and realism.motion.enabled else None
        if motion is not None:
            motion.check_period(self._color_delay, fps, self.streams)
        self._motion = motion
        self._points: tuple[float, np.ndarray] | None = None
        self._ground_truths: dict[str, GroundTruth] = {}
        leds = realism.leds if realism and realism.leds.enabled else None
        self._bloom = None
        if leds is not None and leds.bloom > 0 and leds.bloom_px > 0:
            self._bloom = Bloom(leds.bloom, leds.bloom_px)
        residual_k1 = camera.color_k1 if camera else 0.0
        self._optics = {
            s: self._stream_optics(s, residual_k1 if s == "color" else 0.0, optics)
            for s in self._rendered if s != "depth"
        }  # fmt: skip
        module = mujoco.mj_name2id(rig.model, mujoco.mjtObj.mjOBJ_BODY, CAMERA_PREFIX + "module")
        self._projector = DotProjector(
            rig.model, rig.projector_site, module, spec.projector_dots,
            spec.projector_fov_deg, spec.projector_seed,
        ) if spec.projector_dots else None  # fmt: skip
        if pool is not None and pool.rig is not rig:
            raise ValueError("the renderer pool belongs to another rig")
        self._pool = pool
        self._renderers: dict[str, mujoco.Renderer] = {}
        self._held: dict[str, tuple[np.ndarray, object]] = {}
        self._frame = -1
        self._T_depth = {s: spec.T_depth_lens[s] for s in self.streams}
        self._zfar = rig.model.vis.map.zfar * rig.model.stat.extent

    def _stream_optics(self, stream: str, residual_k1: float, lens: bool) -> StreamOptics | None:
        """The lens of ``stream``: the distortion its camera reports (plus a realistic
        rig's residual k1), with the camera folder's depth of field and vignetting
        when ``lens``; None when it is an ideal pinhole."""
        rig = self.rig
        coeffs = list(rig.intrinsics[stream].coeffs)
        coeffs[0] += residual_k1
        kind = MODE_KIND[stream]
        optics = rig.camera_spec.optics.get(kind) if lens else None
        if lens and optics is None:
            raise ValueError(f"render.optics: the {rig.camera_spec.label} states no optics of "
                             f"its {kind} lens (camera.toml [optics.{kind}])")  # fmt: skip
        if optics is None and not any(coeffs):
            return None
        return StreamOptics(rig.render_intrinsics[stream], tuple(coeffs), optics)

    @property
    def intrinsics(self) -> dict[str, Intrinsics]:
        return {s: self.rig.intrinsics[s] for s in self.streams}

    def start(self) -> None:
        if self._renderers:
            return
        pool = self._pool if self._pool is not None else RendererPool(self.rig)
        self._active_pool = pool
        for s in self._rendered:
            intr = self.rig.intrinsics[s]
            self._renderers[s] = pool.borrow(intr.width, intr.height, self.multisamples[s],
                                             s == "depth")  # fmt: skip

    def stop(self) -> None:
        for r in self._renderers.values():
            if self._pool is not None:
                self._pool.give_back(r)
            else:
                r.close()
        self._renderers = {}

    def _render(self, stream: str, option: mujoco.MjvOption | None = None) -> np.ndarray:
        r = self._renderers[stream]
        r.update_scene(self.rig.data, camera=self.rig.camera_ids[stream], scene_option=option)
        return r.render()

    def render_stream(self, stream: str, dots: np.ndarray | None = None) -> np.ndarray:
        """Render one stream of the current state, sensor model applied."""
        if stream == "depth":
            return self._depth()
        light, held = self._held_light(stream, dots)
        return self._noisers[stream].apply(light, self._rngs[stream], still=held)

    def _scene_pose(self) -> np.ndarray:
        """What the renderer draws from the state: every body, geom, site, camera and
        light pose (m, and rotation entries)."""
        d = self.rig.data
        return np.concatenate([a.ravel() for a in (
            d.xpos, d.xquat, d.geom_xpos, d.geom_xmat, d.site_xpos, d.site_xmat,
            d.cam_xpos, d.cam_xmat, d.light_xpos, d.light_xdir,
        )])  # fmt: skip

    def _still(self, what: str, make) -> tuple[object, bool]:
        """``make()``, made again only when the scene has moved by more than
        ``STILL`` since ``what`` was last made, and whether it was held from then.
        A settled arm sends the same light every frame, so a static configuration
        renders once and only the sensor's noise is drawn anew.  The held value
        itself: never to be written to."""
        pose = self._scene_pose()
        held = self._held.get(what)
        if held is None or not self.reuse_still or np.max(np.abs(held[0] - pose)) > STILL:
            self._held[what] = (pose, make())
            return self._held[what][1], False
        return held[1], True

    def _unless_still(self, what: str, make):
        """A copy of ``_still``'s value: a frame never shares its image with the next."""
        value, _ = self._still(what, make)
        return value.copy() if value is not None else None

    def _depth(self) -> np.ndarray:
        rig, spec, instance = self.rig, self.rig.camera_spec, self.rig.instance
        if self._matched:
            return self._matched_depth()
        intr = rig.render_intrinsics["depth"]

        def geometry() -> DepthGeometry:
            z = self._render("depth")
            z = np.where(z < 0.999 * self._zfar, z, 0).astype(np.float32)
            return depth_geometry(z, intr, spec.baseline, spec.disparity_search, self.sensor.depth)

        return depth_model(
            self._still("depth", geometry)[0], intr, spec.baseline, self.depth_scale,
            spec.disparity_search, self.sensor.depth, self._rngs["depth"],
            instance.realism.depth if instance is not None else None,
            instance.depth_scale if instance is not None else 1.0,
        )  # fmt: skip

    def _matched_depth(self) -> np.ndarray:
        """Z16 depth matched from the IR pair at this instant, brought from each
        imager's true camera to the depth mode's true camera and matched with the
        unit's own f * B (its factory calibration): the pair with its imagers'
        noise, or (``matcher_noise = "d4"``) the noise-free pair, matched once while
        the scene stands still (its fraction of a pixel SGBM's or, with
        ``matcher_subpixel = "geometry"``, the rendered depth's under its window),
        with the D4's disparity noise drawn on it; then scaled by the unit's
        absolute depth error."""
        rig, depth = self.rig, self.sensor.depth
        target = rig.render_intrinsics["depth"]
        fb = rig.intrinsics["depth"].fx * rig.camera_spec.baseline
        dots = self._dots()

        def match(noisy: bool) -> np.ndarray:
            left, right = (
                to_mode(self._noisers[s].apply(self._clean(s, dots), self._rngs[s]) if noisy
                        else self._clean(s, dots), rig.render_intrinsics[s], target)
                for s in ("ir1", "ir2")
            )  # fmt: skip
            true = None
            if depth.matcher_subpixel == "geometry":
                z = self._render("depth")
                z = np.where(z < 0.999 * self._zfar, z, 0)
                true = fb_over(target.fx * rig.camera_spec.baseline, z, z > 0)
            return matched_depth(left, right, fb, depth.matcher_window, true)

        if depth.matcher_noise == "imagers":
            z = match(noisy=True)
        else:
            errors = rig.instance.realism.depth if rig.instance is not None else None
            z = d4_noise(self._unless_still("matched", lambda: match(noisy=False)), fb, depth,
                         errors, self._rngs["depth"])  # fmt: skip
        if rig.instance is not None:
            z = z * np.float32(rig.instance.depth_scale)
        return z16(z, self.depth_scale)

    def _held_light(self, stream: str, dots: np.ndarray | None) -> tuple[np.ndarray, bool]:
        """The light a colour or IR stream collects, before the imager's noise, as
        ``_still`` holds it (never to be written to), and whether it was held."""
        return self._still(stream, lambda: self._light(stream, dots))

    def _clean(self, stream: str, dots: np.ndarray | None) -> np.ndarray:
        """A copy of ``_held_light``'s image."""
        return self._held_light(stream, dots)[0].copy()

    def _light(self, stream: str, dots: np.ndarray | None) -> np.ndarray:
        """The light ``stream`` collects through its lens, before the imager's noise."""
        optics = self._optics[stream]
        image = self._pinhole_light(stream, dots)
        if optics is None:
            return image
        return optics.apply(image, self._seen_depth(stream) if optics.needs_depth else None)

    def _seen_depth(self, stream: str) -> np.ndarray:
        """The depth (m along the axis; 0 where nothing is) each pixel of ``stream``
        sees, for its lens's depth of field: MuJoCo's depth buffer from its camera."""
        intr = self.rig.render_intrinsics[stream]
        key = f"depth:{stream}"
        if key not in self._renderers:
            self._renderers[key] = self._active_pool.borrow(intr.width, intr.height, 0, True)
        r = self._renderers[key]
        r.update_scene(self.rig.data, camera=self.rig.camera_ids[stream])
        z = r.render()
        return np.where(z < 0.999 * self._zfar, z, 0.0).astype(np.float32)

    def _pinhole_light(self, stream: str, dots: np.ndarray | None) -> np.ndarray:
        rig, pbr = self.rig, self._pbr
        if stream == "color":
            if pbr is not None:
                return pbr.light("color", self._pbr_seed("color"))
            with self._visible:
                return self._render("color")
        look = self._infrared
        aim = (rig.data, rig.T_M_camera(stream), rig.T_M_T()[:3, 2])
        if pbr is not None:
            image = pbr.light(stream, self._pbr_seed(stream), look.levels(*aim))
        else:
            with look:
                look.aim(*aim)
                image = cv2.cvtColor(self._render(stream, look.option), cv2.COLOR_RGB2GRAY)
        if self._bloom is not None:
            ir = self.sensor.image
            image = self._bloom.apply(image, look.brightness * ir.exposure * ir.gain)
        if self.emitter:
            if dots is None:
                dots = self._projector.hits(rig.data)
            image = self._projector.draw(
                image, rig.data, dots, rig.T_M_camera(stream), rig.render_intrinsics[stream]
            )
        return image

    def _pbr_seed(self, stream: str) -> int:
        """The path tracer's sampler seed for the stream's next render (its own
        generator: MuJoCo's frames draw nothing from it)."""
        return int(self._pbr_rngs[stream].integers(0, 2**31))

    def ground_truth(self, stream: str) -> GroundTruth | None:
        """The GT of the last frameset at its timestamp (None before the first)."""
        return self._ground_truths.get(stream)

    def _snapshot(self) -> None:
        self._ground_truths = {s: self.rig.ground_truth(s) for s in self.streams}

    def read(self) -> FrameSet:
        """Advance to the next frame time and render every stream."""
        if not self._renderers:
            raise RuntimeError("SimCamera.read() before start(): use `with camera:` or start()")
        k = max(self._frame + 1, int(np.ceil(self.rig.time * self.fps - 1e-6)))
        self.rig.step_to(k / self.fps)
        self._frame = k
        if self._motion is not None:
            timestamp, images = self._expose(k / self.fps)
        else:
            timestamp, images = k / self.fps, self._instant()
        return FrameSet(
            index=k,
            timestamp=timestamp,
            images={s: images[s] for s in self.streams},
            intrinsics=self.intrinsics,
            T_depth_stream=self._T_depth,
            depth_scale=self.depth_scale,
            emitter_on=self.emitter,
        )

    def _dots(self) -> np.ndarray | None:
        if (
            self._projector
            and self.emitter
            and ("ir1" in self._rendered or "ir2" in self._rendered)
        ):
            return self._unless_still("dots", lambda: self._projector.hits(self.rig.data))
        return None

    def _instant(self) -> dict[str, np.ndarray]:
        """Every stream at the frame time (the colour ``color_delay_s`` later)."""
        self._snapshot()
        dots = self._dots()
        images = {s: self.render_stream(s, dots) for s in self.streams if s != "color"}
        if "color" in self.streams:
            if self._color_delay and len(self.streams) > 1:
                # the colour sensor is exposed later than the stereo pair it is paired with
                self.rig.step_to(self.rig.time + self._color_delay)
            images["color"] = self.render_stream("color", dots)
        return images

    def _expose(self, t0: float) -> tuple[float, dict[str, np.ndarray]]:
        """Every stream over its exposure from ``t0`` (the stereo pair's opening):
        sub-frames where the tool moves, the frameset stamped at the middle of
        the stereo exposure, GT snapshot then."""
        m, rig = self._motion, self.rig
        stereo = [s for s in self.streams if s in ("ir1", "ir2")]
        paired = any(s != "color" for s in self.streams)
        events: list[tuple[float, int, str]] = []
        ir_span = m.ir_exposure_s + m.ir_readout_s
        if stereo:
            n = subframe_count(self._speed("ir1"), ir_span, m.blur_step_px)
            ir = (RollingExposure(0.0, m.ir_readout_s, m.ir_exposure_s,
                                  rig.intrinsics["ir1"].height, n)
                  if m.ir_readout_s else GlobalExposure(m.ir_exposure_s, n))  # fmt: skip
            events += [(t0 + t, 0, "ir") for t in ir.times()]
        colour = None
        if "color" in self.streams:
            start = color_start(m, self._color_delay, self._rngs["color"]) if paired else 0.0
            span = m.color_readout_s + m.color_exposure_s
            colour = RollingExposure(
                t0 + start, m.color_readout_s, m.color_exposure_s,
                rig.intrinsics["color"].height,
                subframe_count(self._speed("color"), span, m.blur_step_px),
            )  # fmt: skip
            events += [(t, 2, "color") for t in colour.times()]
        stamp = t0 + ir_span / 2 if paired else float(colour.times().mean())
        events.append((stamp, 1, "stamp"))
        # each sub-frame the renderer's held light, never written to: (image, held from
        # the frame before); a still tool's one sub-frame is its still light
        shots: dict[str, list[tuple[np.ndarray, bool]]] = {s: [] for s in self.streams}
        images: dict[str, np.ndarray] = {}
        for t, _, what in sorted(events):
            rig.step_to(t)
            if what == "ir":
                dots = self._dots()
                for s in stereo:
                    shots[s].append(self._held_light(s, dots))
            elif what == "color":
                shots["color"].append(self._held_light("color", None))
            else:
                self._snapshot()
                if "depth" in self.streams:
                    images["depth"] = self._depth()
        self._remember_points()
        for s in stereo + (["color"] if colour is not None else []):
            if len(shots[s]) == 1:
                light, held = shots[s][0]
            else:
                light, held = self._blend(colour if s == "color" else ir, shots[s]), False
            images[s] = self._noisers[s].apply(light, self._rngs[s], still=held)
        return stamp, images

    @staticmethod
    def _blend(
        exposure: GlobalExposure | RollingExposure, shots: list[tuple[np.ndarray, bool]]
    ) -> np.ndarray:
        """The exposure's image from its sub-frames: each row's weighted mean under a
        rolling shutter, the plain mean under a global one."""
        if isinstance(exposure, RollingExposure):
            return exposure.blend([image for image, _ in shots])
        total = shots[0][0].astype(np.float32)
        for image, _ in shots[1:]:
            total += image
        return to_uint8(np.divide(total, exposure.n, out=total))

    def _speed(self, stream: str) -> float:
        """How fast the tool's points crossed ``stream``'s image over the last frame, px/s."""
        if self._points is None:
            return 0.0
        t, before = self._points
        dt = self.rig.time - t
        if dt <= 0:
            return 0.0
        now = self._tool_points()
        T_c_M = invert(self.rig.T_M_camera(stream))
        intr = self.rig.render_intrinsics[stream]
        a, b = apply(T_c_M, before), apply(T_c_M, now)
        uv = lambda p: intr.fx * p[:, :2] / p[:, 2:3]  # noqa: E731
        return float(np.max(np.linalg.norm(uv(b) - uv(a), axis=1)) / dt)

    def _tool_points(self) -> np.ndarray:
        return np.vstack([self.rig.markers_M(), self.rig.tip_M()[None]])

    def _remember_points(self) -> None:
        self._points = (self.rig.time, self._tool_points())
