"""An independent plant for the contact benchmarks: MuJoCo integrates the arm (its own dynamics,
integrator, joint friction as constraints, armature), a joint-space controller runs at the log
rate with zero-order hold, pushes act at points of the collision surface, and the log is written
as a drive reports it (quantised positions, noisy velocities and torques). ``verdict`` decides
from the truth, with its own least squares on MuJoCo's Jacobians, which pushes are observable.

Needs the ``bench`` extra (``pip install -e '.[bench]'``: mujoco, trimesh).
"""
