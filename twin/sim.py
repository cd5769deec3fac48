"""The simulated backend assembled from a scenario: rig, arm and camera.

Everything a scenario asks for is checked here, before any output exists:
the camera modes against the D435i specification and every configuration
against the arm's joint limits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twin.camera_spec import load_camera_spec
from twin.config import ConfigError
from twin.rig import SimRig
from twin.scenario import Scenario
from twin.sim_arm import SimArm
from twin.sim_camera import SimCamera


@dataclass
class SimBackend:
    """The simulated rig of one run; ``rng`` is the run's only random source."""

    rig: SimRig
    arm: SimArm
    camera: SimCamera
    rng: np.random.Generator


def build_sim(scenario: Scenario) -> SimBackend:
    """Build and validate the simulated rig for ``scenario``; ConfigError names the key."""
    spec = load_camera_spec()
    cam = scenario.camera
    intrinsics = {}
    for stream in cam.streams:
        key = "ir" if stream in ("ir1", "ir2") else stream
        try:
            intrinsics[stream] = spec.mode(stream, cam.size(stream)).intrinsics
        except ValueError as e:
            raise ConfigError(f"camera.{key}: {e}") from None
    rig = SimRig(scenario.tool, intrinsics, spec)
    for i, c in enumerate(scenario.configurations):
        try:
            rig.limits.check(c.q, what=f"configurations[{i}] ({c.name})")
        except ValueError as e:
            raise ConfigError(str(e)) from None
    rng = np.random.default_rng(scenario.seed)
    try:
        camera = SimCamera(rig, cam.streams, cam.fps, cam.emitter, scenario.sensor, rng)
    except ValueError as e:
        raise ConfigError(f"camera: {e}") from None
    return SimBackend(rig, SimArm(rig), camera, rng)
