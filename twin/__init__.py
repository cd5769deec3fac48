"""Digital twin of the tracking benchmark platform.

``import twin`` stays light (numpy only): the simulated backend, which needs
MuJoCo, lives in :mod:`twin.rig`, :mod:`twin.sim_camera` and
:mod:`twin.sim_arm` and is imported explicitly.
"""

__version__ = "0.1.0"
