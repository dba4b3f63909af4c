"""Inverse kinematics: the one damped-least-squares solver every part of forceobs uses.

Thesis Alg. 1 (001, sec. 3.1.5) with a damped pseudo-inverse ``J# = J^T (J J^T + lambda^2
I)^-1`` (:func:`dls_step`), orientation error ``R log3(R^T R_d)`` (world axes,
LOCAL_WORLD_ALIGNED), and a null-space posture ``dq = J# e + (I - J# J) k_n (q_posture - q)``.
Every iterate is projected into the joint limits; a target reachable only past one is a
:class:`~forceobs.errors.ConvergenceError` naming the joint.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from forceobs.errors import ConvergenceError
from forceobs.model.joints import limited_coordinates

if TYPE_CHECKING:
    from forceobs.model.robot import Robot


def dls_step(J: np.ndarray, e: np.ndarray, damping: float) -> np.ndarray:
    """Damped least-squares step ``J^T (J J^T + damping^2 I)^-1 e`` (joint space, nv)."""
    m = J.shape[0]
    return J.T @ np.linalg.solve(J @ J.T + damping * damping * np.eye(m), e)


def _bounded(model: pin.Model) -> tuple[np.ndarray, np.ndarray] | None:
    """Finite position limits of a model whose configuration is a vector (nq == nv)."""
    if model.nq != model.nv:
        return None
    lo, hi = np.asarray(model.lowerPositionLimit), np.asarray(model.upperPositionLimit)
    finite = limited_coordinates(model) & (hi > lo)
    if not finite.any():
        return None
    return np.where(finite, lo, -np.inf), np.where(finite, hi, np.inf)


def solve_ik(robot: Robot, frame: int, positions: np.ndarray, rotation: np.ndarray | None,
             q_init: np.ndarray, posture: np.ndarray | None = None, *, damping: float = 1e-4,
             null_gain: float = 1.0, tol: float = 1e-9, max_iter: int = 200,
             times: np.ndarray | None = None, respect_limits: bool = True) -> np.ndarray:
    """Joint positions (N, nq) that put ``frame`` at each target, warm-started along the path.

    Args:
        frame: Frame index of the tool.
        positions: Targets in m, world frame, (N, 3); ``rotation``: (3, 3) in world, or ``None``.
        q_init: Start guess for the first target (nq,); ``posture``: null-space posture (nq,),
            default ``q_init``.
        damping: Damping ``lambda`` of the pseudo-inverse.
        null_gain: Posture gain per iteration (1: a Newton step on ``min |q - posture|^2``).
        tol: Stop when the task error norm is below this (m, rad).
        max_iter: Iterations per target (the first one gets 10x more).
        times: Time of each target in s, for error messages.

    Raises:
        ConvergenceError: A target was not reached (out of reach, singular, or only past a
            joint limit); says which target and, for a limit, which joint.
    """
    model, data = robot.model, robot.model.createData()
    posture = np.asarray(q_init if posture is None else posture, float)
    q = np.asarray(q_init, float).copy()
    limits = _bounded(model) if respect_limits else None
    if limits is not None:
        q = np.clip(q, *limits)
    m = 3 if rotation is None else 6
    eye = np.eye(model.nv)
    out = np.empty((len(positions), model.nq))
    LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    for i, target in enumerate(np.asarray(positions, float)):
        err_norm = np.inf
        if i >= 2 and model.nq == model.nv:   # predict along the path: fewer iterations
            q = 2.0 * out[i - 1] - out[i - 2]
            if limits is not None:
                q = np.clip(q, *limits)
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
            step = dls_step(J, e, damping)
            null = 0.0
            if model.nv > m:  # projector of the (undamped) pseudo-inverse: no leak into the task
                P = eye - J.T @ np.linalg.solve(J @ J.T + 1e-12 * np.eye(m), J)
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
            if limits is not None:
                q = np.clip(q, *limits)
        if err_norm >= max(tol * 10, 1e-8):
            when = f" at t = {times[i]:.3f} s" if times is not None else f" (sample {i})"
            why = "the target is out of reach or singular"
            if limits is not None:
                at = np.flatnonzero((q <= limits[0] + 1e-12) | (q >= limits[1] - 1e-12))
                if at.size:
                    names = ", ".join(model.names[int(k) + 1] for k in at)
                    why = f"the target needs joint(s) {names} past their limits"
            raise ConvergenceError(
                f"inverse kinematics of frame {model.frames[frame].name!r}{when}", err_norm,
                limit, f"{why}; move the table (table=Table(origin=...), CLI --table FILE) "
                       "or the waypoints, pass another posture (--posture), or drop the tool "
                       "orientation (\"orientation\": null in the --trajectory file)")
        out[i] = q
    return out


def solve_pose(robot: Robot, frame: int, target: pin.SE3, q_init: np.ndarray, *,
               tol: float = 1e-11, max_iter: int = 20) -> np.ndarray:
    """Joint positions that put ``frame`` at the pose ``target`` (one target, full pose)."""
    return solve_ik(robot, frame, target.translation[None], target.rotation, q_init,
                    damping=1e-6, tol=tol, max_iter=max_iter)[0]
