"""The robot model: everything the estimators take their kinematics and dynamics from.

:mod:`.robot` (``load_robot``, ``Robot``), :mod:`.description` (robot description files),
:mod:`.dynamics` (M, C, g, ``C^T v``, frames; per sample and batched), :mod:`.snapshot` (one
kinematics pass at ``q``), :mod:`.spatial` (wrench and SE(3) helpers), :mod:`.kinematics` (the
one IK solver), :mod:`.urdf` (the URDF builder).
"""

from forceobs.model.dynamics import Dynamics
from forceobs.model.robot import Robot, available_robots, load_robot

__all__ = ["Dynamics", "Robot", "available_robots", "load_robot"]
