"""Tool gravity compensation for a wrist or flange F/T sensor.

At static poses ``q_k`` the sensor (frame ``S`` of the Robot, axes ``R_k`` in the world) reads
the tool's weight plus its offsets:
``f_k = m R_k^T g + b_f`` and ``tau_k = c x (m R_k^T g) + b_tau = -[R_k^T g]x (m c) + b_tau``.
Both are linear in the unknowns, so ``(m, b_f)`` and ``(m c, b_tau)`` come from two least-squares
problems; the centre of mass is ``c = (m c) / m``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from forceobs.errors import InvalidParameter, finite_array
from forceobs.model.spatial import skew, transform_wrench
from forceobs.sensors.ft.bias import check_wrench_series

if TYPE_CHECKING:
    from forceobs.model.robot import Robot


@dataclass(frozen=True)
class ToolLoad:
    """The tool as the sensor sees it (sensor axes).

    Attributes:
        mass: Tool mass, kg.
        com: Centre of mass from the sensor origin, m.
        force_offset: Sensor force offset, N.
        torque_offset: Sensor torque offset, N m.
        residual_rms: RMS of the fit residual ``(force N, torque N m)``.
        condition: Condition numbers of the two least-squares problems ``(force, torque)``
            (column-scaled); large values mean the poses do not separate the unknowns.
        mass_std: Standard error of the mass, kg (from the residual; 0 for an exact fit).
        com_std: Standard errors of the centre of mass (3,), m.
        spread_deg: Largest angle between the gravity directions of the poses, deg.
    """

    mass: float
    com: np.ndarray
    force_offset: np.ndarray
    torque_offset: np.ndarray
    residual_rms: tuple[float, float] = (0.0, 0.0)
    condition: tuple[float, float] = (1.0, 1.0)
    mass_std: float = 0.0
    com_std: np.ndarray = field(default_factory=lambda: np.zeros(3))
    spread_deg: float = 180.0


def _gravity_in_sensor(robot: Robot, Q: np.ndarray, sensor_frame: str) -> np.ndarray:
    Q = np.atleast_2d(finite_array("q", Q))
    if Q.ndim != 2 or Q.shape[1] != robot.nq:
        raise InvalidParameter("q", Q.shape, f"needs {robot.nq} columns for robot {robot.name!r}")
    _, R = robot.dynamics.frame_placement_batch(Q, sensor_frame)
    g = np.asarray(robot.model.gravity.linear, float)
    return np.einsum("nji,j->ni", R, g)                 # R_k^T g


def tool_wrench(robot: Robot, Q: np.ndarray, load: ToolLoad, sensor_frame: str,
                with_offsets: bool = True) -> np.ndarray:
    """Predicted sensor reading (N, 6) of the tool's weight (plus offsets) at poses ``Q``."""
    gs = _gravity_in_sensor(robot, Q, sensor_frame)
    weight = np.concatenate([load.mass * gs, np.zeros_like(gs)], axis=1)   # at the CoM
    # from the centre of mass to the sensor origin (sensor axes): moment c x f
    w = transform_wrench(weight, (np.eye(3), load.com))
    if with_offsets:
        w = w + np.concatenate([load.force_offset, load.torque_offset])
    return w


def _lstsq(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
    """Column-scaled least squares: solution, covariance, condition number, residual."""
    scale = np.maximum(np.linalg.norm(A, axis=0), 1e-300)
    As = A / scale
    x, *_ = np.linalg.lstsq(As, b, rcond=None)
    sv = np.linalg.svd(As, compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")
    r = As @ x - b
    dof = max(len(b) - A.shape[1], 1)
    cov = np.linalg.pinv(As.T @ As) * float(r @ r) / dof / np.outer(scale, scale)
    return x / scale, cov, cond, r


def identify_tool_load(robot: Robot, Q: np.ndarray, wrench: np.ndarray, sensor_frame: str, *,
                       max_condition: float = 1e3) -> ToolLoad:
    """Least-squares tool mass, centre of mass and sensor offsets from static poses.

    Args:
        Q: Static configurations (K, nq).
        wrench: Mean sensor reading at each pose (K, 6), sensor axes.
        max_condition: Refuse pose sets whose column-scaled problem has a larger condition number
            (poses within a degree: the centre of mass trades for the offsets).

    Raises:
        InvalidParameter: Wrong shapes, too few or too similar poses (the gravity directions in
            the sensor must span space), or a non-positive identified mass.
    """
    w = np.atleast_2d(np.asarray(wrench, float))
    if w.ndim != 2 or w.shape[1] != 6:
        raise InvalidParameter("wrench", w.shape, "give one mean reading [fx fy fz mx my mz] "
                               "per pose, shape (K, 6), in N and N m")
    check_wrench_series(np.arange(len(w), dtype=float), w)
    gs = _gravity_in_sensor(robot, Q, sensor_frame)
    if len(gs) != len(w):
        raise InvalidParameter("wrench", w.shape, f"needs one row per pose ({len(gs)})")
    K = len(w)
    eye = np.broadcast_to(np.eye(3), (K, 3, 3))
    Af = np.concatenate([gs[:, :, None], eye], axis=2).reshape(3 * K, 4)
    At = np.concatenate([-skew(gs), eye], axis=2).reshape(3 * K, 6)
    if np.linalg.matrix_rank(At, tol=1e-6 * np.abs(At).max()) < 6:
        raise InvalidParameter("Q", f"{K} poses",
                               "the gravity directions in the sensor frame do not span space; "
                               "add poses with at least 3 clearly different tool orientations")
    xf, cov_f, cond_f, rf = _lstsq(Af, w[:, :3].reshape(-1))
    xt, cov_t, cond_t, rt = _lstsq(At, w[:, 3:].reshape(-1))
    u = gs / np.linalg.norm(gs, axis=1, keepdims=True)
    spread = float(np.degrees(np.arccos(np.clip((u @ u.T).min(), -1.0, 1.0))))
    if max(cond_f, cond_t) > max_condition:
        raise InvalidParameter("Q", f"{K} poses within {spread:.2g} deg",
                               f"the poses are too similar to separate the centre of mass from "
                               f"the sensor offsets (condition number {max(cond_f, cond_t):.3g} "
                               f"> {max_condition:g}); tilt the tool by tens of degrees about "
                               "at least two axes between poses")
    m = float(xf[0])
    if m <= 0:
        raise InvalidParameter("wrench", f"mass {m:.4g} kg",
                               "identified mass is not positive; check the sign of the readings")
    mass_std = float(np.sqrt(max(cov_f[0, 0], 0.0)))
    # c = (m c) / m: first-order propagation of both errors
    mc = xt[:3]
    com_var = np.diag(cov_t)[:3] / m**2 + (mc / m**2) ** 2 * mass_std**2
    return ToolLoad(m, mc / m, xf[1:].copy(), xt[3:].copy(),
                    (float(np.sqrt(np.mean(rf**2))), float(np.sqrt(np.mean(rt**2)))),
                    (cond_f, cond_t), mass_std, np.sqrt(np.maximum(com_var, 0.0)), spread)


def compensate_tool_load(robot: Robot, Q: np.ndarray, wrench: np.ndarray, load: ToolLoad,
                         sensor_frame: str) -> np.ndarray:
    """Readings (N, 6) minus the tool's weight and the offsets: the external wrench on the tool,
    sensor axes, moment about the sensor origin (static weight; no tool inertia)."""
    w = np.atleast_2d(np.asarray(wrench, float))
    return w - tool_wrench(robot, Q, load, sensor_frame)
