"""The simulated 3-DoF arm (the `Arm` protocol) on the rig's MuJoCo joints.

Position actuators drive the prismatic axis (metres) and the two revolute
joints (radians).  A command outside the joint limits raises ValueError
before anything moves.  ``follow`` starts a trajectory and returns; the rig's
physics advances as the camera reads frames, or in ``wait``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from twin.interfaces import ArmState, JointLimits, JointTrajectory
from twin.sim.rig import SETTLED, SimRig

#: Home: the middle of the rail, tool facing the camera.
HOME = (0.1, 0.0, 0.0)


class SimArm:
    """The arm of a :class:`SimRig`."""

    def __init__(
        self, rig: SimRig, settle_tol: float = SETTLED, settle_timeout: float = 5.0
    ) -> None:
        self.rig, self.settle_tol, self.settle_timeout = rig, settle_tol, settle_timeout

    @property
    def limits(self) -> JointLimits:
        return self.rig.limits

    def state(self) -> ArmState:
        rig = self.rig
        return ArmState(rig.q, rig.qd, rig.time, moving=rig.following)

    def home(self) -> None:
        self.move_to(HOME)

    def move_to(self, q: Sequence[float]) -> ArmState:
        """Drive to ``q`` and step the physics until the joints have settled."""
        self.rig.set_target(np.asarray(q, float))
        if not self.rig.settle(self.settle_tol, timeout=self.settle_timeout):
            err = np.abs(self.rig.q - np.asarray(q, float)).max()
            raise RuntimeError(
                f"arm did not settle at q = {list(q)} within {self.settle_timeout} s "
                f"(joint error {err:.3g})"
            )
        return self.state()

    def follow(self, trajectory: JointTrajectory) -> None:
        """Start tracking ``trajectory``: first steps to its start sample, then runs it."""
        for i, q in enumerate(trajectory.q):
            self.limits.check(q, what=f"trajectory sample {i}")
        self.move_to(trajectory.q[0])
        self.rig.set_reference(trajectory)

    def wait(self) -> ArmState:
        """Step the physics to the end of the current trajectory."""
        self.rig.step_to(self.rig.reference_end)
        return self.state()
