"""Joint reference from a Cartesian tool path, through the one IK solver (thesis Alg. 1,
:func:`forceobs.model.kinematics.solve_ik`).

Each path sample starts from the previous solution. The solutions on a coarse grid of knots are
joined, phase by phase, by cubic splines with zero end velocity (every phase of the wiping task
starts and ends at rest), which give smooth position, velocity and acceleration references.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from scipy.interpolate import CubicSpline

from forceobs.errors import InvalidParameter
from forceobs.model.kinematics import solve_ik
from forceobs.sim.contact import Table
from forceobs.sim.setup import start_posture
from forceobs.sim.trajectory import Reference, WipingTask

if TYPE_CHECKING:
    from forceobs.model.robot import Robot


def check_limits(robot: Robot, Q: np.ndarray, times: np.ndarray) -> None:
    """Raise a clear error when the reference leaves the joint position limits."""
    lo, hi = robot.lower_limits, robot.upper_limits
    bad = (Q < lo - 1e-9) | (Q > hi + 1e-9)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        names = robot.dof_names if robot.nq == robot.nv else [f"q_{i}" for i in range(robot.nq)]
        raise InvalidParameter(
            "trajectory", f"{names[col]}={Q[row, col]:.3f} rad at t = {times[row]:.3f} s",
            f"leaves the joint limits [{lo[col]:.3f}, {hi[col]:.3f}]; move the table or the "
            "waypoints, or pass another posture")


def tool_rotation(robot: Robot, frame: int, table: Table, task: WipingTask,
                  posture: np.ndarray) -> np.ndarray | None:
    """Target tool orientation in world for the task (``None``: position-only task)."""
    o = task.orientation
    if o is None or robot.nv < 6:
        return None
    if isinstance(o, np.ndarray):
        return table.rotation @ o
    # "down": tool z against the normal, tool x = start posture's x projected on the surface
    n = table.normal
    x = robot.dynamics.frame_placement(posture, frame).rotation[:, 0]
    x = x - n * (x @ n)
    if np.linalg.norm(x) < 1e-6:
        x = table.rotation[:, 0]
    x /= np.linalg.norm(x)
    z = -n
    return np.column_stack([x, np.cross(z, x), z])


def plan_reference(robot: Robot, task: WipingTask, table: Table, force: float,
                   control_dt: float, *, frame: str | int | None = None,
                   posture: np.ndarray | None = None, knot_dt: float = 0.01) -> Reference:
    """Joint reference of a wiping task at the control rate (IK on knots + cubic spline).

    Args:
        task: The wiping task (waypoints in the table frame).
        table: The table (its pose and stiffness set the penetration depth, eq. 4.2).
        force: Requested normal force in N; ``control_dt``, ``knot_dt``: periods in s.
        frame: Tool frame (default the robot's tool frame).
        posture: Start guess and null-space posture, default :func:`start_posture`.

    Raises:
        ConvergenceError: IK failed at some time.
        InvalidParameter: The reference leaves the joint limits.
    """
    fid = robot.frame_id(frame)
    posture = start_posture(robot) if posture is None else np.asarray(posture, float)
    if posture.shape != (robot.nq,):
        raise InvalidParameter("posture", posture.tolist(), f"needs {robot.nq} joint values")
    depth = table.penetration_for_force(force)
    T = task.duration
    starts = task.phase_starts
    # knots per phase, phase boundaries included: every phase starts and ends at rest
    pieces = [np.linspace(starts[i], starts[i + 1],
                          max(int(np.ceil(task.durations[i] / knot_dt)), 4) + 1) for i in range(5)]
    tk = np.unique(np.concatenate(pieces))
    pk, _, _, _ = task.cartesian(tk, depth)
    R = tool_rotation(robot, fid, table, task, posture)
    Qk = solve_ik(robot, fid, table.to_world(pk), R, posture, posture, times=tk)
    n = int(round(T / control_dt))
    t = np.arange(n + 1) * control_dt
    same = robot.nq == robot.nv
    D = Qk if same else np.array([pin.difference(robot.model, Qk[0], qk) for qk in Qk])
    d, v, a = (np.zeros((len(t), robot.nv)) for _ in range(3))
    for i, knots in enumerate(pieces):
        sel = np.searchsorted(tk, knots)
        spline = CubicSpline(knots, D[sel], axis=0, bc_type="clamped")   # v = 0 at both ends
        m = (t >= starts[i]) & ((t < starts[i + 1]) if i < 4 else (t <= starts[5] + 1e-12))
        d[m], v[m], a[m] = spline(t[m]), spline(t[m], 1), spline(t[m], 2)
    q = d if same else np.array([pin.integrate(robot.model, Qk[0], x) for x in d])
    check_limits(robot, q, t)
    p, _, _, phase = task.cartesian(t, depth)
    return Reference(t, q, v, a, phase, table.to_world(p))
