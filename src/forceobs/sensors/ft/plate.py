"""Sensor matrix, wrench shift and contact point of a 6-axis F/T sensor (thesis 001, sec. 3.2.3).

``s_w = [s_f; s_tau]`` (N, N m) about the sensor origin; a contact at ``r`` (m, sensor axes)
gives ``c_w = A_s s_w``, ``A_s = [[I, 0], [-R, I]]``, ``R = [r]x`` (eq. 3.11; the thesis prints
``+R`` in eq. 3.8 and 3.12, a slip: docs/flange.md), Pinocchio's dual action of ``SE3(I, r)^-1``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from forceobs.errors import InvalidParameter, finite_array
from forceobs.model.spatial import (
    line_of_action,
    se3,
    shift_wrench,
    tangent_basis,
    transform_wrench,
)


def sensor_matrix(r: np.ndarray) -> np.ndarray:
    """``A_s`` (6, 6): sensor wrench -> contact wrench at ``r`` (eq. 3.5-3.11, sign fixed)."""
    return se3(None, finite_array("r", r).reshape(3)).inverse().toDualActionMatrix()


def sensor_to_contact(sensor_wrench: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Contact wrench at point ``r`` (m, sensor axes) from sensor wrench(es) (6,) or (N, 6)."""
    return shift_wrench(finite_array("sensor_wrench", sensor_wrench), finite_array("r", r))


def contact_to_sensor(contact_wrench: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Sensor wrench from a contact wrench at ``r``: ``s_tau = c_tau + r x c_f`` (eq. 3.9)."""
    return shift_wrench(finite_array("contact_wrench", contact_wrench), -finite_array("r", r))


def _force_ok(f: np.ndarray, min_force: float) -> np.ndarray:
    return np.linalg.norm(f, axis=-1) >= min_force


@dataclass
class ContactPoints:
    """Contact points located on a plane.

    Attributes:
        points: Contact points in m, sensor axes, (N, 3) (NaN where not valid).
        torque: Free contact torque about the plane normal in N m (N,) (0 with ``pure_force``).
        valid: Force large enough and not parallel to the plane (N,).
    """

    points: np.ndarray
    torque: np.ndarray
    valid: np.ndarray


def contact_point_on_plane(wrench: np.ndarray, plane_point: ArrayLike, plane_normal: ArrayLike,
                           *, free_torque: bool = True, min_force: float = 0.5,
                           strict: bool = True) -> ContactPoints:
    """Where the force of a (pure) contact wrench meets a known plane (eq. 3.12).

    With ``free_torque`` the contact may also apply a torque about the normal (a wiping pad's
    T_z): ``s_tau = r x f + tau n`` is solved for ``r`` in the plane and ``tau``.

    Args:
        wrench: Sensor wrench(es) (6,) or (N, 6), N and N m, about the sensor origin.
        plane_point, plane_normal: Plane point, m, and its normal (any norm), sensor axes.
        min_force: Smallest force (N) that is located.
        strict: Raise for an unlocatable sample instead of marking it invalid.

    Raises:
        InvalidParameter: Force too small, or parallel to the plane (with ``strict``).
    """
    w = np.asarray(wrench, float)
    if w.shape[-1:] != (6,) or w.ndim > 2:
        raise InvalidParameter("wrench", w.shape, "give sensor wrenches [fx fy fz mx my mz] of "
                               "shape (6,) or (N, 6), N and N m")
    if strict:
        w = finite_array("wrench", w)
    single = w.ndim == 1
    W = np.atleast_2d(w)
    p0 = finite_array("plane_point", plane_point).reshape(3)
    n = finite_array("plane_normal", plane_normal).reshape(3)
    if np.linalg.norm(n) == 0:
        raise InvalidParameter("plane_normal", n.tolist(), "must be a non-zero vector")
    n = n / np.linalg.norm(n)
    a, b = tangent_basis(n)
    Wp = shift_wrench(W, p0)          # moments about the plane point
    f, m = Wp[:, :3], Wp[:, 3:]
    fn = f @ n
    fmag = np.maximum(np.linalg.norm(f, axis=1), 1e-300)
    with np.errstate(invalid="ignore"):
        valid = (np.isfinite(W).all(axis=1) & _force_ok(f, min_force)
                 & (np.abs(fn) >= 1e-3 * fmag))
    pts = np.full((len(W), 3), np.nan)
    tau = np.full(len(W), np.nan)
    fv, mv = f[valid], m[valid]
    if free_torque:
        # u (a x f) + v (b x f) + tau n = m, one 3x3 system per sample
        A = np.stack([np.cross(a, fv), np.cross(b, fv), np.broadcast_to(n, fv.shape)], axis=-1)
        u, v, t_ = np.linalg.solve(A, mv[..., None])[..., 0].T
    else:
        p_line, _, _ = line_of_action(np.hstack([fv, mv]), min_force=0.0)
        x = p_line - ((p_line @ n) / fn[valid])[:, None] * fv
        u, v, t_ = x @ a, x @ b, np.zeros(len(fv))
    pts[valid] = p0 + u[:, None] * a + v[:, None] * b
    tau[valid] = t_
    if strict and not valid.all():
        i = int(np.argmin(valid))
        raise InvalidParameter("wrench", W[i].round(6).tolist(),
                               f"row {i}: cannot locate the contact: force below min_force="
                               f"{min_force} N or parallel to the plane; drop the sample or pass "
                               "strict=False")
    if single:
        return ContactPoints(pts[0], tau[:1], valid[:1])
    return ContactPoints(pts, tau, valid)


@dataclass(frozen=True)
class ForcePlate:
    """The thesis force plate: a top plate on one 6-axis sensor (sec. 3.2.3, Table 3.2).

    Attributes:
        size: ``(L, W)`` of the top plate in m (thesis: 0.3 x 0.3).
        surface_height: Height of the top surface above the sensor origin, m.
        sensor_placement: Placement of the sensor (and plate) frame in the world.
    """

    size: tuple[float, float] = (0.3, 0.3)
    surface_height: float = 0.0205
    sensor_placement: pin.SE3 = field(default_factory=pin.SE3.Identity)

    def __post_init__(self) -> None:
        size = np.asarray(self.size, float)
        if size.shape != (2,) or not (np.isfinite(size).all() and (size > 0).all()):
            raise InvalidParameter("size", self.size, "give the plate's (L, W) as two positive "
                                   "lengths in m")
        if not np.isfinite(self.surface_height):
            raise InvalidParameter("surface_height", self.surface_height,
                                   "give the top surface's height above the sensor in m")
        if not isinstance(self.sensor_placement, pin.SE3):
            raise InvalidParameter("sensor_placement", type(self.sensor_placement).__name__,
                                   "give a pinocchio.SE3 (forceobs.model.spatial.se3(R, p))")

    def contact_wrench_to_sensor(self, force: ArrayLike, point: ArrayLike,
                                 torque_z: ArrayLike = 0.0) -> np.ndarray:
        """Sensor reading (N, 6) for forces (N, 3) at surface points (N, 2 or 3), plate axes."""
        f = np.atleast_2d(finite_array("force", force))
        p = self._surface_points(point)
        cw = np.zeros((max(len(f), len(p)), 6))
        cw[:, :3] = f
        cw[:, 5] = torque_z
        return contact_to_sensor(cw, p)

    def _surface_points(self, point: ArrayLike) -> np.ndarray:
        """Points (N, 3) in m, plate axes; ``(x, y)`` pairs are put on the top surface."""
        p = np.atleast_2d(finite_array("point", point))
        if p.shape[1] == 2:
            p = np.column_stack([p, np.full(len(p), self.surface_height)])
        if p.ndim != 2 or p.shape[1] != 3:
            raise InvalidParameter("point", p.shape, "give (x, y) on the surface or (x, y, z), m")
        return p

    def locate(self, wrench: np.ndarray, *, free_torque: bool = True, min_force: float = 0.5,
               strict: bool = False) -> ContactPoints:
        """Contact points on the top surface (plate axes) from sensor wrenches; points off the
        plate are marked invalid."""
        cp = contact_point_on_plane(wrench, [0.0, 0.0, self.surface_height], [0.0, 0.0, 1.0],
                                    free_torque=free_torque, min_force=min_force, strict=strict)
        pts = np.atleast_2d(cp.points)
        with np.errstate(invalid="ignore"):
            inside = ((np.abs(pts[:, 0]) <= self.size[0] / 2)
                      & (np.abs(pts[:, 1]) <= self.size[1] / 2))
        cp.valid = cp.valid & inside
        return cp

    def contact_wrench_world(self, wrench: np.ndarray, point: np.ndarray) -> np.ndarray:
        """Contact wrench at ``point`` (plate axes; ``(x, y)`` on the surface) expressed in world
        axes at that point, (N, 6)."""
        cw = sensor_to_contact(np.atleast_2d(finite_array("wrench", wrench)),
                               self._surface_points(point))
        R = self.sensor_placement.rotation
        return transform_wrench(cw, (R, np.zeros(3)))
