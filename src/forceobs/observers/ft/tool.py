"""Tool gravity compensation for a wrist or flange F/T sensor.

At static poses ``q_k`` the sensor (frame ``S`` of the Robot, axes ``R_k`` in the world) reads
the tool's weight plus its offsets:
``f_k = m R_k^T g + b_f`` and ``tau_k = c x (m R_k^T g) + b_tau = -[R_k^T g]x (m c) + b_tau``.
Both are linear in the unknowns, so ``(m, b_f)`` and ``(m c, b_tau)`` come from two least-squares
problems; the centre of mass is ``c = (m c) / m``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ...errors import InvalidParameter, finite_array
from ...spatial import skew
from .bias import _series

if TYPE_CHECKING:
    from ...robot import Robot


@dataclass(frozen=True)
class ToolLoad:
    """The tool as the sensor sees it (sensor axes).

    Attributes:
        mass: Tool mass, kg.
        com: Centre of mass from the sensor origin, m.
        force_offset: Sensor force offset, N.
        torque_offset: Sensor torque offset, N m.
        residual_rms: RMS of the fit residual ``(force N, torque N m)``.
    """

    mass: float
    com: np.ndarray
    force_offset: np.ndarray
    torque_offset: np.ndarray
    residual_rms: tuple[float, float] = (0.0, 0.0)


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
    f = load.mass * gs
    w = np.concatenate([f, np.cross(load.com, f)], axis=1)
    if with_offsets:
        w = w + np.concatenate([load.force_offset, load.torque_offset])
    return w


def identify_tool_load(robot: Robot, Q: np.ndarray, wrench: np.ndarray, sensor_frame: str
                       ) -> ToolLoad:
    """Least-squares tool mass, centre of mass and sensor offsets from static poses.

    Args:
        robot: The robot carrying the sensor.
        Q: Static configurations (K, nq).
        wrench: Mean sensor reading at each pose (K, 6), sensor axes.
        sensor_frame: The sensor's frame in the model.

    Raises:
        InvalidParameter: Too few or too similar poses (the gravity directions in the sensor
            must span space), or a non-positive identified mass.
    """
    w = np.atleast_2d(np.asarray(wrench, float))
    _series(np.arange(len(w), dtype=float), w)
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
    xf, *_ = np.linalg.lstsq(Af, w[:, :3].reshape(-1), rcond=None)
    xt, *_ = np.linalg.lstsq(At, w[:, 3:].reshape(-1), rcond=None)
    m = float(xf[0])
    if m <= 0:
        raise InvalidParameter("wrench", f"mass {m:.4g} kg",
                               "identified mass is not positive; check the sign of the readings")
    rf = Af @ xf - w[:, :3].reshape(-1)
    rt = At @ xt - w[:, 3:].reshape(-1)
    return ToolLoad(m, xt[:3] / m, xf[1:].copy(), xt[3:].copy(),
                    (float(np.sqrt(np.mean(rf**2))), float(np.sqrt(np.mean(rt**2)))))


def compensate_tool_load(robot: Robot, Q: np.ndarray, wrench: np.ndarray, load: ToolLoad,
                         sensor_frame: str) -> np.ndarray:
    """Readings (N, 6) minus the tool's weight and the offsets: the external wrench on the tool,
    sensor axes, moment about the sensor origin (static weight; no tool inertia)."""
    w = np.atleast_2d(np.asarray(wrench, float))
    return w - tool_wrench(robot, Q, load, sensor_frame)
