"""Flat table contact: Hunt-Crossley normal force ``F_n = k x^alpha + lambda x^alpha xdot`` (N,
clipped at 0) and Coulomb + viscous surface friction along the sliding direction (thesis 001,
eq. 3.1-3.2, slip corrected), in the table frame (origin at the centre of the top, z along the
outward normal). docs/simulator.md.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from forceobs.errors import InvalidParameter


def _rotation(value: Any) -> np.ndarray:
    R = np.asarray(value, float)
    if R.shape != (3, 3) or not np.allclose(R.T @ R, np.eye(3), atol=1e-6) \
            or np.linalg.det(R) < 0:
        raise InvalidParameter("rotation", value, "must be a 3x3 rotation matrix (columns = "
                                                  "table x, y, normal axes in world)")
    return R


@dataclass
class Table:
    """A flat table top and its contact parameters.

    Attributes:
        origin: Centre of the table top in m, world frame, shape (3,).
        rotation: Table frame axes in world (columns x, y, normal z), shape (3, 3).
        size: Extent ``[lx, ly]`` in m along the table x and y axes (contact only inside).
        stiffness: Hunt-Crossley ``k`` in N/m^alpha (eq. 3.1).
        exponent: Hunt-Crossley ``alpha`` (1.5 for a sphere on a plane, Hertz).
        damping: Hunt-Crossley ``lambda`` in N s/m^(alpha+1) (eq. 3.1).
        mu_s: Coulomb coefficient of the surface friction (eq. 3.2), thesis 0.4.
        mu_k: Viscous coefficient of the surface friction in N s/m (eq. 3.2), thesis 0.3.
        slip_velocity: Sliding speed in m/s below which the Coulomb direction is regularised.
    """

    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    size: tuple[float, float] = (1.0, 1.0)
    stiffness: float = 3.0e5
    exponent: float = 1.5
    damping: float = 1.5e5
    mu_s: float = 0.4
    mu_k: float = 0.3
    slip_velocity: float = 0.01

    def __post_init__(self) -> None:
        self.origin = np.asarray(self.origin, float).reshape(-1)
        if self.origin.shape != (3,) or not np.isfinite(self.origin).all():
            raise InvalidParameter("origin", self.origin, "must be 3 finite numbers (m, world)")
        self.rotation = _rotation(self.rotation)
        size = tuple(float(s) for s in np.atleast_1d(self.size))
        if len(size) != 2 or min(size) <= 0:
            raise InvalidParameter("size", self.size, "must be [lx, ly], both > 0 m")
        self.size = (size[0], size[1])
        for name in ("stiffness", "exponent", "slip_velocity"):
            if not getattr(self, name) > 0:
                raise InvalidParameter(name, getattr(self, name), "must be > 0")
        for name in ("damping", "mu_s", "mu_k"):
            if not getattr(self, name) >= 0:
                raise InvalidParameter(name, getattr(self, name), "must be >= 0")

    @property
    def normal(self) -> np.ndarray:
        """Outward surface normal in world axes, shape (3,)."""
        return self.rotation[:, 2].copy()

    def to_world(self, points: np.ndarray) -> np.ndarray:
        """Table-frame points (..., 3) in m to world points (..., 3)."""
        return np.asarray(points, float) @ self.rotation.T + self.origin

    def to_table(self, points: np.ndarray) -> np.ndarray:
        """World points (..., 3) in m to table-frame points (..., 3)."""
        return (np.asarray(points, float) - self.origin) @ self.rotation

    def penetration_for_force(self, force: float) -> float:
        """Static penetration depth in m that gives normal force ``force`` N (eq. 4.2)."""
        if force < 0:
            raise InvalidParameter("force", force, "the normal force must be >= 0 N")
        return (force / self.stiffness) ** (1.0 / self.exponent)

    def force(self, position: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """Contact force on the robot point in N, world axes, shape (3,) (zero off the table).

        Args:
            position: Point position in m, world frame, shape (3,).
            velocity: Point linear velocity in m/s, world axes, shape (3,).
        """
        return self.kernel()(np.asarray(position, float), np.asarray(velocity, float))[0]

    def kernel(self, zero: np.ndarray | None = None
               ) -> Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, bool]]:
        """A fast ``(p, v) -> (force (3,), in_contact)`` for the simulation inner loop.

        Off contact it returns the array ``zero`` itself (default a new zero array), so callers
        can test ``force is zero`` instead of comparing values.
        """
        R = self.rotation
        nx, ny, nz = (float(c) for c in R[:, 2])
        ax, ay, az = (float(c) for c in R[:, 0])
        bx, by, bz = (float(c) for c in R[:, 1])
        ox, oy, oz = (float(c) for c in self.origin)
        hx, hy = 0.5 * self.size[0], 0.5 * self.size[1]
        k, alpha, lam = float(self.stiffness), float(self.exponent), float(self.damping)
        mu_s, mu_k, vs2 = float(self.mu_s), float(self.mu_k), float(self.slip_velocity) ** 2
        if zero is None:
            zero = np.zeros(3)

        def contact(p: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, bool]:
            px, py, pz = p.tolist()
            dx, dy, dz = px - ox, py - oy, pz - oz
            x = -(nx * dx + ny * dy + nz * dz)            # penetration depth, m
            if x <= 0.0:
                return zero, False
            if abs(ax * dx + ay * dy + az * dz) > hx or abs(bx * dx + by * dy + bz * dz) > hy:
                return zero, False
            vx, vy, vz = v.tolist()
            vn = nx * vx + ny * vy + nz * vz              # outward normal velocity
            xa = x ** alpha
            fn = k * xa - lam * xa * vn                   # eq. 3.1, xdot = -vn
            if fn <= 0.0:                                 # separating: no pulling force
                return zero, True
            tx, ty, tz = vx - vn * nx, vy - vn * ny, vz - vn * nz
            c = mu_s * fn / math.sqrt(tx * tx + ty * ty + tz * tz + vs2) + mu_k  # eq. 3.2
            return np.array((fn * nx - c * tx, fn * ny - c * ty, fn * nz - c * tz)), True

        return contact

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready settings (``origin``, ``rotation`` as a 3x3 list, ``size`` and parameters)."""
        return {"origin": self.origin.tolist(), "rotation": self.rotation.tolist(),
                "size": list(self.size), "stiffness": self.stiffness, "exponent": self.exponent,
                "damping": self.damping, "mu_s": self.mu_s, "mu_k": self.mu_k,
                "slip_velocity": self.slip_velocity}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Table:
        """Inverse of :meth:`to_dict` (missing keys take the defaults)."""
        known = {k: data[k] for k in ("origin", "rotation", "size", "stiffness", "exponent",
                                      "damping", "mu_s", "mu_k", "slip_velocity") if k in data}
        return cls(**known)
