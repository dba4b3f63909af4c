"""Compliant force-torque sensor: deflection <-> wrench through the calibrated compliance.

Paper 002, eq. (19)-(20): ``s_p_s' = C_p f_s``, ``s_phi_s' = C_phi m_s`` (diagonal by default,
or a full SPD 6x6). ``xi = [p; phi]`` (m, rad) is the pose of the tool-side flange ``s'`` in the
robot-side frame ``s`` (``s_R_s' = exp(phi)``); ``wrench`` is what the environment exerts on the
tool (N, N m, sensor axes, about the sensor origin), ``xi = C w``. The calibration ``frame``
(``robot`` or ``tool``) and what it changes: docs/flange.md.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from forceobs.errors import InvalidParameter, finite_array

#: Flanges a calibration can refer to: robot side ``s`` or tool side ``s'``.
FRAMES = ("robot", "tool")


def _six(name: str, value: object) -> np.ndarray:
    """(6,) or (N, 6) finite floats, else a clear error naming ``name``."""
    a = finite_array(name, value)
    if a.ndim not in (1, 2) or a.shape[-1] != 6:
        raise InvalidParameter(name, a.shape, "give 6 components (6,) or (N, 6): "
                               "[x, y, z, alpha, beta, gamma] in m, rad or [f; m] in N, N m")
    return a


class CompliantSensor:
    """A compliant 6-axis sensor that measures its deflection (SCHUNK-type, paper 002 sec. 3).

    Attributes:
        compliance: 6x6 compliance ``C`` mapping ``[f; m]`` (N, N m) to ``[p; phi]`` (m, rad).
        stiffness: Its inverse ``K = C^-1``.
        ranges: Deflection ranges ``[x, y, z, alpha, beta, gamma]`` in m and rad, or ``None``.
    """

    def __init__(self, compliance: Sequence[float] | np.ndarray, *,
                 ranges: ArrayLike | None = None, frame: str = "robot") -> None:
        """Build from a diagonal (6,) ``[c_x, c_y, c_z, c_alpha, c_beta, c_gamma]`` or a 6x6 matrix.

        Args:
            compliance: In m/N (translation) and rad/(N m) (rotation).
            ranges: Optional deflection ranges (6,) in m and rad, used by :meth:`saturation`.
            frame: The flange the calibration refers to: ``robot`` (``s``, the URDF's sensor
                frame) or ``tool`` (the deflected ``s'``); see docs/flange.md.

        Raises:
            InvalidParameter: Not finite, wrong shape, not symmetric or not positive definite.
        """
        if frame not in FRAMES:
            raise InvalidParameter("frame", frame, f"use one of {', '.join(FRAMES)}: the flange "
                                   "the sensor's calibration refers to")
        self.frame = frame
        C = finite_array("compliance", compliance)
        if C.shape == (6,):
            C = np.diag(C)
        if C.shape != (6, 6):
            raise InvalidParameter("compliance", C.shape, "give 6 diagonal values or a 6x6 matrix")
        if not np.allclose(C, C.T, rtol=1e-9, atol=1e-15 * np.abs(C).max()):
            raise InvalidParameter("compliance", "non-symmetric 6x6",
                                   "a compliance matrix must be symmetric (C = C^T)")
        eig = np.linalg.eigvalsh(C)
        if eig.min() <= 1e-12 * max(eig.max(), 1e-300):
            raise InvalidParameter(
                "compliance", np.round(eig, 12).tolist(),
                "singular or not positive definite (eigenvalues shown); every axis needs a "
                "positive compliance in m/N or rad/(N m)")
        self.compliance = C
        self.stiffness = np.linalg.inv(C)
        self.stiffness = 0.5 * (self.stiffness + self.stiffness.T)
        self.ranges = None if ranges is None else finite_array("ranges", ranges).reshape(6)

    def __repr__(self) -> str:
        d = np.diag(self.compliance)
        return f"CompliantSensor(diag={np.array2string(d, precision=3)}, frame={self.frame!r})"

    @classmethod
    def from_ranges(cls, force_range: Sequence[float], moment_range: Sequence[float],
                    translation_range: Sequence[float], rotation_range: Sequence[float], *,
                    frame: str = "robot") -> CompliantSensor:
        """Uncoupled sensor whose full force range gives its full deflection range.

        Args:
            force_range: ``[fx, fy, fz]`` in N at full deflection.
            moment_range: ``[mx, my, mz]`` in N m at full deflection.
            translation_range: ``[x, y, z]`` in m.
            rotation_range: ``[alpha, beta, gamma]`` in rad.
        """
        w = np.concatenate([np.broadcast_to(np.asarray(force_range, float), 3),
                            np.broadcast_to(np.asarray(moment_range, float), 3)])
        xi = np.concatenate([np.broadcast_to(np.asarray(translation_range, float), 3),
                             np.broadcast_to(np.asarray(rotation_range, float), 3)])
        if (w <= 0).any() or not np.isfinite(w).all():
            raise InvalidParameter("force/moment range", w.tolist(), "must be positive and finite")
        return cls(xi / w, ranges=xi, frame=frame)

    @classmethod
    def schunk_unit(cls) -> CompliantSensor:
        """The small unit of paper 002 sec. 5: +-1 mm, +-1 deg at 300 N, 7 N m (15 N m about x)."""
        rad = np.deg2rad(1.0)
        return cls.from_ranges([300.0] * 3, [15.0, 7.0, 7.0], [1e-3] * 3, [rad] * 3)

    # ------------------------------------------------------------------ eq. (19)-(20)
    def deflection(self, wrench: np.ndarray) -> np.ndarray:
        """Deflection ``[p; phi]`` (m, rad) for a sensor wrench (6,) or (N, 6) (eq. 19-20)."""
        return _six("wrench", wrench) @ self.compliance.T

    def wrench(self, deflection: np.ndarray) -> np.ndarray:
        """Wrench (N, N m) at the sensor from a measured deflection (6,) or (N, 6)."""
        return _six("deflection", deflection) @ self.stiffness.T

    def saturation(self, deflection: np.ndarray) -> np.ndarray:
        """Fraction of the range used per axis, ``|xi| / range`` (needs :attr:`ranges`)."""
        if self.ranges is None:
            raise InvalidParameter("ranges", None, "construct the sensor with ranges= first")
        return np.abs(_six("deflection", deflection)) / self.ranges

    @staticmethod
    def pose(deflection: np.ndarray) -> pin.SE3:
        """Exact pose ``s_T_s'`` of the tool-side flange: ``(exp3(phi), p)`` as a ``pin.SE3``."""
        xi = _six("deflection", deflection).reshape(-1)
        if xi.shape != (6,):
            raise InvalidParameter("deflection", xi.shape, "give one deflection (6,)")
        return pin.SE3(pin.exp3(xi[3:]), xi[:3].copy())

    @staticmethod
    def deflection_of(pose: pin.SE3) -> np.ndarray:
        """Inverse of :meth:`pose`: ``[p; log3(R)]`` of a deflection pose ``s_T_s'``."""
        return np.concatenate([pose.translation, pin.log3(pose.rotation)])
