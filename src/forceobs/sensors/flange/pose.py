"""Pose bookkeeping of a compliant sensor at the flange (paper 002, eq. 4-16, 23-24).

Frames (paper 002, fig. 3): ``s`` the robot-side sensor frame, ``s'`` its deflected tool side,
``a`` the TCP the forward kinematics computes (``T_a``, as if the sensor were rigid), ``a'`` the
displaced TCP, ``o`` the object (contact) pose, ``d`` the desired pose, ``r`` the programmed
reference. All placements are ``pinocchio.SE3``; ``s_T_a`` comes from the URDF through a Robot.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from forceobs.errors import InvalidParameter, finite_array
from forceobs.sensors.flange.compliance import CompliantSensor

if TYPE_CHECKING:
    from forceobs.model.robot import Robot

METHODS = ("exact", "twist")


def as_pose(name: str, value: object) -> pin.SE3:
    """A placement as ``pinocchio.SE3``: an SE3 or a 4x4 homogeneous matrix (rotation checked)."""
    if isinstance(value, pin.SE3):
        return value
    T = np.asarray(value, dtype=float) if not isinstance(value, str) else np.zeros(0)
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise InvalidParameter(name, T.shape if T.size != 1 else value,
                               "give a pinocchio.SE3 or a finite 4x4 homogeneous matrix (m)")
    R = T[:3, :3]
    if (np.abs(R.T @ R - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0
            or np.abs(T[3] - [0, 0, 0, 1]).max() > 1e-12):
        raise InvalidParameter(name, np.round(T, 6).tolist(),
                               "is not a rigid transform (rotation block R^T R = I, det +1, "
                               "last row 0 0 0 1)")
    return pin.SE3(R.copy(), T[:3, 3].copy())


def one_deflection(value: object, name: str = "deflection") -> np.ndarray:
    """One deflection ``[p; phi]`` (6,), finite, else a clear error."""
    xi = finite_array(name, value)
    if xi.size != 6:
        raise InvalidParameter(name, xi.shape, "give one deflection [x, y, z, alpha, beta, "
                               "gamma] (6,) in m and rad")
    return xi.reshape(6)


@dataclass(frozen=True)
class ToolGeometry:
    """Where the TCP sits on the tool side of the sensor, read from a Robot's frames.

    Attributes:
        sensor_T_tcp: ``s_T_a``, placement of the TCP in the sensor frame (m).
        sensor_frame: Name of the sensor frame in the robot model.
        tcp_frame: Name of the TCP frame.
    """

    sensor_T_tcp: pin.SE3
    sensor_frame: str = "ft_sensor"
    tcp_frame: str = "tcp"

    def __post_init__(self) -> None:
        object.__setattr__(self, "sensor_T_tcp", as_pose("sensor_T_tcp", self.sensor_T_tcp))

    @property
    def d(self) -> np.ndarray:
        """Sensor-to-TCP offset ``d = s_p_a`` in m, sensor axes (eq. 18)."""
        return np.asarray(self.sensor_T_tcp.translation, float).copy()

    @classmethod
    def from_robot(cls, robot: Robot, sensor_frame: str = "ft_sensor",
                   tcp_frame: str | None = "tcp") -> ToolGeometry:
        """``s_T_a`` from the URDF: both frames must ride on the same joint (a rigid tool).

        Raises:
            FrameNotFound: A frame is not in the model.
            InvalidParameter: The two frames move relative to each other.
        """
        fs, fa = robot.frame_id(sensor_frame), robot.frame_id(tcp_frame)
        frames = robot.model.frames
        if frames[fs].parentJoint != frames[fa].parentJoint:
            raise InvalidParameter("tcp_frame", tcp_frame,
                                   f"is not rigidly attached to {sensor_frame!r}; pick frames of "
                                   "the same tool body")
        sTa = robot.dynamics.at(robot.neutral()).relative_placement(fa, fs)
        return cls(sTa, robot.model.frames[fs].name, robot.model.frames[fa].name)

    def compliance_at_tcp(self, sensor: CompliantSensor) -> np.ndarray:
        """Compliance seen at the TCP, ``C_a = Ad(a_T_s) C Ad(a_T_s)^T`` (6x6, TCP axes)."""
        Ad = self.sensor_T_tcp.inverse().toActionMatrix()
        return Ad @ sensor.compliance @ Ad.T


def _method(method: str) -> str:
    if method not in METHODS:
        raise InvalidParameter("method", method, f"use one of {', '.join(METHODS)}")
    return method


def displaced_tcp(sensor_T_tcp: pin.SE3, deflection: np.ndarray, method: str = "exact") -> pin.SE3:
    """Displacement ``a_T_a' = a_T_o`` of the TCP by the sensor deflection ``[p; phi]`` (m, rad).

    ``exact``: ``s_T_a^-1 . s_T_s' . s_T_a`` (eq. 11); ``twist``: eq. (23)-(24), ``a_p_a' =
    R^T(s_p_s' - d x s_phi_s')``, ``a_phi_a' = R^T s_phi_s'`` (``R = s_R_a``; the paper writes
    ``s_R_s'`` for the rotation vector in eq. 23), as ``(exp3(a_phi_a'), a_p_a')``.
    """
    xi = one_deflection(deflection)
    sensor_T_tcp = as_pose("sensor_T_tcp", sensor_T_tcp)
    if _method(method) == "exact":
        return sensor_T_tcp.actInv(CompliantSensor.pose(xi) * sensor_T_tcp)
    tw = sensor_T_tcp.actInv(pin.Motion(xi[:3], xi[3:]))
    return pin.SE3(pin.exp3(tw.angular), tw.linear.copy())


def tcp_displacement(sensor_T_tcp: pin.SE3, deflection: np.ndarray, method: str = "exact"
                     ) -> np.ndarray:
    """TCP displacement ``[a_p_a'; a_phi_a']`` (m, rad; TCP axes) for a sensor deflection (6,)."""
    if _method(method) == "twist":
        xi = one_deflection(deflection)
        return sensor_T_tcp.actInv(pin.Motion(xi[:3], xi[3:])).vector.copy()
    M = displaced_tcp(sensor_T_tcp, deflection, "exact")
    return np.concatenate([M.translation, pin.log3(M.rotation)])


def twist_error(sensor_T_tcp: pin.SE3, deflection: np.ndarray) -> tuple[float, float]:
    """Difference between the twist approximation and the exact transform (m, rad).

    Returns:
        ``(translation error, rotation error)`` of ``a_T_a'`` by eq. (23)-(24) against eq. (11).
    """
    ex = displaced_tcp(sensor_T_tcp, deflection, "exact")
    tw = displaced_tcp(sensor_T_tcp, deflection, "twist")
    diff = ex.actInv(tw)
    return float(np.linalg.norm(tw.translation - ex.translation)), float(
        np.linalg.norm(pin.log3(diff.rotation)))


def object_pose(tcp_pose: pin.SE3, displacement: pin.SE3) -> pin.SE3:
    """Object (contact) pose ``T_o = T_a . a_T_o`` (eq. 10)."""
    return tcp_pose * displacement


OFFSETS = ("paper", "tcp", "tcp_diagonal")


def desired_offset(sensor: CompliantSensor, wrench_td: np.ndarray,
                   geometry: ToolGeometry | None = None, mode: str = "paper") -> pin.SE3:
    """Offset ``o_T_d`` of the desired from the object pose for a desired TCP wrench (eq. 5-6).

    Args:
        sensor: The compliant sensor.
        wrench_td: Desired ``[f_td; m_td]`` the tool exerts on the object, N and N m, TCP axes.
        geometry: Sensor-to-TCP placement, needed by the ``tcp`` modes.
        mode: ``paper``: the sensor's ``C_p``, ``C_phi`` blocks as they are (eq. 5-6);
            ``tcp``: the full compliance seen at the TCP (:meth:`ToolGeometry.compliance_at_tcp`,
            exact for full contact); ``tcp_diagonal``: its diagonal, i.e. eq. (5)-(6) with
            uncoupled compliances referred to the TCP (the right normal force, and a force
            gives no desired rotation).
    """
    w = finite_array("wrench_td", wrench_td).reshape(6)
    if mode not in OFFSETS:
        raise InvalidParameter("mode", mode, f"use one of {', '.join(OFFSETS)}")
    if mode == "paper":
        C = sensor.compliance.copy()
    else:
        if geometry is None:
            raise InvalidParameter("geometry", None, f"mode={mode!r} needs the tool geometry")
        C = geometry.compliance_at_tcp(sensor)
    if mode == "paper":
        C[:3, 3:] = 0.0
        C[3:, :3] = 0.0
    elif mode == "tcp_diagonal":
        C = np.diag(np.diag(C))
    xi = C @ w
    return pin.SE3(pin.exp3(xi[3:]), xi[:3])


def desired_pose(object_pose_: pin.SE3, offset: pin.SE3, reference: pin.SE3 | None = None,
                 sensed: tuple[bool, ...] | np.ndarray = (True,) * 6) -> pin.SE3:
    """Desired pose of eq. (7): ``T_o . o_T_d`` for sensed components, ``T_r`` for the others.

    Args:
        object_pose_: ``T_o`` (eq. 10).
        offset: ``o_T_d`` (eq. 5-6).
        reference: ``T_r``, needed when some component is not sensed.
        sensed: Mask over ``[x, y, z, alpha, beta, gamma]``: the position in reference-frame
            coordinates ``R_r^T (p - p_r)`` and the rotation vector ``log3(R_r^T R)`` (the
            convention of :mod:`.inhibit`); unsensed components keep the reference's value.
    """
    full = object_pose_ * offset
    mask = np.asarray(sensed, bool).reshape(6)
    if mask.all():
        return full
    if reference is None:
        raise InvalidParameter("reference", None, "give T_r when some component is not sensed")
    # not log6: its linear part mixes position and rotation, so a sensed x, y, z would move
    R_r = reference.rotation
    e = np.concatenate([R_r.T @ (full.translation - reference.translation),
                        pin.log3(R_r.T @ full.rotation)])
    e[~mask] = 0.0
    return pin.SE3(R_r @ pin.exp3(e[3:]), reference.translation + R_r @ e[:3])


def desired_pose_point_surface(object_pose_: pin.SE3, offset: pin.SE3,
                               reference_rotation: np.ndarray) -> pin.SE3:
    """Point-surface desired pose (eq. 8-9, 14): ``p_d = p_o + R_r o_p_d``, ``R_d = R_r``."""
    R_r = np.asarray(reference_rotation, float)
    return pin.SE3(R_r, object_pose_.translation + R_r @ offset.translation)


def desired_pose_eq15(tcp_pose: pin.SE3, sensor_T_tcp: pin.SE3, deflection: np.ndarray,
                      reference_rotation: np.ndarray, offset_translation: np.ndarray) -> pin.SE3:
    """Eq. (15)-(16) written out (valid for ``s_R_a = I``):

    ``p_d = p_a + R_a s_p_s' + R_a (s_R_s' - I) s_p_a + R_r C_p f_td``, ``R_d = R_r``.
    """
    xi = one_deflection(deflection)
    R_a, p_a = tcp_pose.rotation, tcp_pose.translation
    Rs = pin.exp3(xi[3:])
    d = sensor_T_tcp.translation
    R_r = np.asarray(reference_rotation, float)
    p = p_a + R_a @ xi[:3] + R_a @ (Rs - np.eye(3)) @ d + R_r @ np.asarray(offset_translation)
    return pin.SE3(R_r, p)
