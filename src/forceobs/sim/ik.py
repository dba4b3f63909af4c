"""Joint reference from a Cartesian tool path: the Jacobian-inverse iteration of thesis Alg. 1.

Alg. 1 (thesis 001, sec. 3.1.5) iterates ``theta += J^+ (x_d - FK(theta))`` until the error is
below a threshold. Here the pseudo-inverse is damped (``J^T (J J^T + lambda^2 I)^-1``) so it stays
bounded near singular poses, the task is the tool position (and, when asked, its orientation,
error ``log3(R^T R_d)``), and redundant arms follow a posture in the null space of the task::

    dq = J# e + (I - J# J) k_n (q_posture - q)

Each path sample starts from the previous solution. The solutions on a coarse grid of knots are
joined, phase by phase, by cubic splines with zero end velocity (every phase of the wiping task
starts and ends at rest), which give smooth position, velocity and acceleration references.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from scipy.interpolate import CubicSpline

from ..errors import ConvergenceError, InvalidParameter
from .contact import Table
from .trajectory import Reference, WipingTask


def start_posture(robot) -> np.ndarray:  # noqa: ANN001
    """IK start guess and null-space posture: the robot's set-up (built-in or automatic)."""
    from .setup import robot_setup

    return np.array(robot_setup(robot).posture, float)


def solve_ik(robot, frame: int, positions: np.ndarray, rotation: np.ndarray | None,  # noqa: ANN001
             q_init: np.ndarray, posture: np.ndarray | None = None, *, damping: float = 1e-4,
             null_gain: float = 1.0, tol: float = 1e-9, max_iter: int = 200,
             times: np.ndarray | None = None) -> np.ndarray:
    """Joint positions that put ``frame`` at each target, warm-started along the path.

    Args:
        robot: The :class:`~forceobs.Robot`.
        frame: Frame index of the tool.
        positions: Targets in m, world frame, shape (N, 3).
        rotation: Target orientation (3, 3) in world, or ``None`` for a position-only task.
        q_init: Start guess for the first target, shape (nq,).
        posture: Null-space posture (nq,), default ``q_init``.
        damping: Damping ``lambda`` of the pseudo-inverse.
        null_gain: Gain of the posture task per iteration (1: Newton step on
            ``min |q - posture|^2`` in the task's null space).
        tol: Stop when the task error norm is below this (m, rad).
        max_iter: Iterations per target (the first one gets 10x more).
        times: Time of each target in s, for error messages.

    Returns:
        Joint positions, shape (N, nq).

    Raises:
        ConvergenceError: A target was not reached (out of reach or singular); says which one.
    """
    model, data = robot.model, robot.model.createData()
    posture = np.asarray(q_init if posture is None else posture, float)
    q = np.asarray(q_init, float).copy()
    m = 3 if rotation is None else 6
    eye = np.eye(model.nv)
    out = np.empty((len(positions), model.nq))
    lam2 = damping ** 2
    LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    for i, target in enumerate(np.asarray(positions, float)):
        err_norm = np.inf
        if i >= 2 and model.nq == model.nv:   # predict along the path: fewer iterations
            q = 2.0 * out[i - 1] - out[i - 2]
        limit = max_iter * (10 if i == 0 else 1)
        for _ in range(limit):
            pin.framesForwardKinematics(model, data, q)
            oMf = data.oMf[frame]
            e = np.empty(m)
            e[:3] = target - oMf.translation
            if rotation is not None:
                e[3:] = oMf.rotation @ pin.log3(oMf.rotation.T @ rotation)
            err_norm = float(np.linalg.norm(e))
            J = pin.computeFrameJacobian(model, data, q, frame, LWA)[:m]
            JJt = J @ J.T
            step = J.T @ np.linalg.solve(JJt + lam2 * np.eye(m), e)
            null = 0.0
            if model.nv > m:  # projector of the (undamped) pseudo-inverse: no leak into the task
                P = eye - J.T @ np.linalg.solve(JJt + 1e-12 * np.eye(m), J)
                dn = P @ (null_gain * pin.difference(model, q, posture))
                null = float(np.abs(dn).max())
                step += dn
            # converged on the task AND on the posture (a unique, smooth redundancy resolution)
            if err_norm < tol and null < 10 * tol:
                break
            big = np.abs(step).max()
            if big > 0.2:                                 # keep far-away first solves stable
                step *= 0.2 / big
            q = pin.integrate(model, q, step)
        if err_norm >= max(tol * 10, 1e-8):
            when = f" at t = {times[i]:.3f} s" if times is not None else f" (sample {i})"
            raise ConvergenceError(
                f"inverse kinematics of frame {model.frames[frame].name!r}{when}", err_norm,
                limit, "the target is out of reach or singular; move the table "
                       "(table=Table(origin=...), CLI --table FILE) or the waypoints, pass "
                       "another posture (--posture), or drop the tool orientation "
                       "(\"orientation\": null in the --trajectory file)")
        out[i] = q
    return out


def check_limits(robot, Q: np.ndarray, times: np.ndarray) -> None:  # noqa: ANN001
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


def tool_rotation(robot, frame: int, table: Table, task: WipingTask,  # noqa: ANN001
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


def plan_reference(robot, task: WipingTask, table: Table, force: float,  # noqa: ANN001
                   control_dt: float, *, frame: str | int | None = None,
                   posture: np.ndarray | None = None, knot_dt: float = 0.01) -> Reference:
    """Joint reference of a wiping task at the control rate (IK on knots + cubic spline).

    Args:
        robot: The robot.
        task: The wiping task (waypoints in the table frame).
        table: The table (its pose and stiffness set the penetration depth, eq. 4.2).
        force: Requested normal force in N.
        control_dt: Control (and log) period in s.
        frame: Tool frame (default the robot's tool frame).
        posture: Start guess and null-space posture, default :func:`start_posture`.
        knot_dt: Spacing of the IK knots in s.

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
