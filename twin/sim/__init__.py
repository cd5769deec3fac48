"""The MuJoCo backend of the twin: the rig, its arm and camera, the sensor
models, the projector and the simulated scanner.

``MUJOCO_GL`` is chosen here, once, before any module of this package
imports MuJoCo: without a display the twin renders through Mesa's EGL
(docs/camera.md).  Import the modules themselves (``twin.sim.rig``, ...); this
package's ``__init__`` loads nothing heavy.
"""

import os

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"
