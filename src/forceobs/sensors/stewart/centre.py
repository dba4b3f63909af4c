"""Compliance centre of a Stewart platform (paper 003_601787e99828aefe, eq. (15)).

At the compliance centre ``c`` the matrix ``J_c^T J_c`` of the twist Jacobian (``dl/dt = J_c
[v_c; omega]``) is diagonal: a force through ``c`` only translates the plate and a moment only
rotates it, so the shell centred there sees no moment from a force normal to it. We find ``c``
numerically for any platform by least squares on the normalised off-diagonal terms
``A_ij / sqrt(A_ii A_jj)`` of ``A = J_c^T J_c``, and report the largest one left.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from forceobs.sensors.stewart.platform import StewartPlatform

_OFF = ~np.eye(6, dtype=bool)


@dataclass(frozen=True)
class ComplianceCentre:
    """Result of :func:`compliance_centre`.

    Attributes:
        offset: The centre in the axes of ``frame``, relative to its origin, m, shape (3,).
        position: The centre in world coordinates at pose ``h``, m, shape (3,).
        jtj: ``J_c^T J_c`` at the centre, rows/columns ``[x, y, z, rx, ry, rz]`` (translations
            dimensionless, rotations m^2, mixed m), shape (6, 6).
        off_diagonal: Largest ``|A_ij| / sqrt(A_ii A_jj)``, i != j (0: exactly diagonal).
        frame: The plate frame the offset is given in.
        h: The pose it was computed at.
    """

    offset: np.ndarray
    position: np.ndarray
    jtj: np.ndarray
    off_diagonal: float
    frame: str
    h: np.ndarray

    @property
    def diagonal(self) -> np.ndarray:
        """Diagonal of ``J_c^T J_c``, ``[x, y, z, rx, ry, rz]``."""
        return np.diag(self.jtj).copy()

    @property
    def diagonal_h_order(self) -> np.ndarray:
        """The diagonal in the paper's order ``[x, y, z, phi (z), theta (y), psi (x)]`` (eq. 15)."""
        d = self.diagonal
        return d[[0, 1, 2, 5, 4, 3]]


def normalised_off_diagonal(A: np.ndarray) -> np.ndarray:
    """``A_ij / sqrt(A_ii A_jj)`` for i != j (30 values) of a positive definite (6, 6) matrix."""
    d = np.sqrt(np.diag(A))
    return (A / np.outer(d, d))[_OFF]


def compliance_centre(platform: StewartPlatform, h: np.ndarray | None = None, *,
                      frame: str | None = None, start: np.ndarray | None = None
                      ) -> ComplianceCentre:
    """Point of the plate where ``J^T J`` is (closest to) diagonal, eq. (15).

    Args:
        h: Pose (default: home, ``h = 0``).
        frame: Plate frame to search around (default: the plate frame of ``h``'s origin).
        start: Initial offset in that frame, m (default: its origin).
    """
    h = np.zeros(6) if h is None else np.asarray(h, float)
    frame = frame or platform.platform_frame

    def jtj(c: np.ndarray) -> np.ndarray:
        Jc = platform.twist_jacobian(h, frame, c)
        return Jc.T @ Jc

    sol = least_squares(lambda c: normalised_off_diagonal(jtj(c)),
                        np.zeros(3) if start is None else np.asarray(start, float),
                        x_scale=platform.scale, xtol=1e-14, ftol=1e-14, gtol=1e-14)
    c = sol.x
    A = jtj(c)
    placement = platform.robot.dynamics.frame_placement(h, frame)
    return ComplianceCentre(offset=c.copy(), position=placement.act(c),
                            jtj=A, off_diagonal=float(np.max(np.abs(normalised_off_diagonal(A)))),
                            frame=frame, h=h.copy())
