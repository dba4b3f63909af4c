"""Large-scale compliant sensor from two small units and three spring pairs (paper 002, sec. 5).

Two units in series (each ``+-1 mm``, ``+-1 deg``); ``2 x 3`` springs at radius ``r`` (0, 120,
240 deg in the yz-plane, main axis x; axial ``s_x``, lateral ``s_yz``) carry the load. The
stiffness is assembled from the layout, so eq. (31)-(36) are results (docs/flange.md).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from forceobs.errors import InvalidParameter
from forceobs.model.spatial import se3
from forceobs.sensors.flange.compliance import CompliantSensor


def _pos(name: str, v: float) -> float:
    if not np.isfinite(v) or v <= 0:
        raise InvalidParameter(name, v, "must be a positive finite number")
    return float(v)


def spring_positions(radius: float, angles_deg: Sequence[float] = (0.0, 120.0, 240.0),
                     per_site: int = 2) -> np.ndarray:
    """Spring attachment points (n, 3) in m: ``(0, r sin a, r cos a)``, ``per_site`` per angle."""
    r = _pos("radius", radius)
    a = np.deg2rad(np.asarray(angles_deg, float))
    pts = np.stack([np.zeros_like(a), r * np.sin(a), r * np.cos(a)], axis=1)
    return np.repeat(pts, int(per_site), axis=0)


def spring_stiffness_matrix(positions: np.ndarray, s_x: float, s_yz: float) -> np.ndarray:
    """6x6 stiffness ``K`` (``w = K xi``) of linear springs at ``positions`` (n, 3).

    A spring at ``p`` sees the displacement ``u = v + omega x p`` of the tool flange and pushes
    back with ``diag(s_x, s_yz, s_yz) u``; its wrench about the centre is ``[f; p x f]``. With
    ``cMp`` the spring's point frame (axes of the centre, origin ``p``), ``u`` is the linear part
    of the flange twist moved to ``p`` (the SE(3) action of ``pMc``) and ``[f; p x f]`` the force
    moved back to the centre (the dual action of ``cMp``).
    """
    S = np.diag([_pos("s_x", s_x), _pos("s_yz", s_yz), _pos("s_yz", s_yz)])
    K = np.zeros((6, 6))
    for p in np.asarray(positions, float):
        cMp = se3(None, p)
        B = cMp.inverse().toActionMatrix()[:3]     # u = B [v; omega]
        G = cMp.toDualActionMatrix()[:, :3]        # wrench = G f
        K += G @ S @ B
    return 0.5 * (K + K.T)


@dataclass(frozen=True)
class LargeSensorDesign:
    """Result of :func:`design_large_sensor` (SI units; order ``[x, y, z, alpha, beta, gamma]``).

    Attributes:
        s_x: Axial stiffness of one spring, N/m (eq. 31).
        s_yz: Lateral stiffness of one spring, N/m (eq. 32-33).
        radius: Spring radius r, m.
        stiffness: 6x6 stiffness of the springs (plus the units, if given), N/m, N m/rad.
        deflection_range: Measurable deflection, m and rad (units in series).
        unit_range: Deflection range of one small unit, m and rad.
        force_range: ``[fx, fy, fz]`` at full deflection, N.
        moment_range: ``[mx, my, mz]`` at full deflection, N m.
        moment_factors: ``m / (r^2 s angle)`` of eq. (34)-(36), ``[6, 3, 3]`` for the paper.
    """

    s_x: float
    s_yz: float
    radius: float
    stiffness: np.ndarray
    deflection_range: np.ndarray
    unit_range: np.ndarray
    force_range: np.ndarray
    moment_range: np.ndarray
    moment_factors: np.ndarray

    @property
    def range_ratio(self) -> np.ndarray:
        """Deflection range over one unit's (2 for two units in series)."""
        return self.deflection_range / self.unit_range

    @property
    def yz_isotropic(self) -> bool:
        """Rotational stiffness about any axis in the yz-plane is the same (eq. 35 = eq. 36)."""
        Kr = self.stiffness[4:, 4:]
        return bool(np.isclose(Kr[0, 0], Kr[1, 1], rtol=1e-9)
                    and abs(Kr[0, 1]) <= 1e-9 * abs(Kr[0, 0]))

    def sensor(self) -> CompliantSensor:
        """The designed sensor as a :class:`CompliantSensor` (with its deflection ranges)."""
        return CompliantSensor(np.linalg.inv(self.stiffness), ranges=self.deflection_range)

    def table(self) -> str:
        """Markdown summary of the design."""
        f, m, xr = self.force_range, self.moment_range, self.deflection_range
        rows = [("s_x (one spring)", f"{self.s_x:.4g} N/m"),
                ("s_yz (one spring)", f"{self.s_yz:.4g} N/m"),
                ("radius r", f"{self.radius * 1e3:.4g} mm"),
                ("deflection range", f"+-{xr[0] * 1e3:.3g} mm, +-{np.rad2deg(xr[3]):.3g} deg "
                                     f"({self.range_ratio[0]:.3g}x one unit)"),
                ("force range fx, fy, fz", ", ".join(f"{v:.4g}" for v in f) + " N"),
                ("moment range mx, my, mz", ", ".join(f"{v:.4g}" for v in m) + " N m"),
                ("factors eq. 34-36", ", ".join(f"{v:.4g}" for v in self.moment_factors)),
                ("isotropic in yz (eq. 35 = 36)", str(self.yz_isotropic))]
        body = "\n".join(f"| {a} | {b} |" for a, b in rows)
        return "| quantity | value |\n| --- | --- |\n" + body


def design_large_sensor(axial_force: float, lateral_force: float, radius: float, *,
                        units: int = 2, unit_translation: float = 1e-3,
                        unit_rotation: float = np.deg2rad(1.0),
                        angles_deg: Sequence[float] = (0.0, 120.0, 240.0), per_site: int = 2,
                        unit: CompliantSensor | None = None) -> LargeSensorDesign:
    """Spring stiffnesses for wanted force ranges, and the ranges that result (sec. 5).

    Args:
        axial_force: Wanted ``f_x`` range (main axis), N, reached at full deflection (eq. 31).
        lateral_force: Wanted ``f_y = f_z`` range, N (eq. 32-33).
        radius: Radius r of the spring circle, m.
        units: Small measuring units in series (the paper uses 2: twice the deflection range).
        unit_translation: Range of one unit, m (paper: 1 mm).
        unit_rotation: Range of one unit, rad (paper: 1 deg).
        angles_deg: Angular positions of the spring sites in the yz-plane.
        per_site: Springs per site (2 in the paper: 2 x 3 springs).
        unit: Optional small unit whose own springs (``units`` of them in series) add in
            parallel to the external springs; ``None`` neglects them as the paper does.
    """
    n_units = int(units)
    if n_units < 1:
        raise InvalidParameter("units", units, "needs at least one measuring unit")
    xr = _pos("unit_translation", unit_translation) * n_units
    ar = _pos("unit_rotation", unit_rotation) * n_units
    n = len(angles_deg) * int(per_site)
    if n < 3:
        raise InvalidParameter("angles_deg", list(angles_deg), "needs at least 3 springs")
    s_x = _pos("axial_force", axial_force) / (n * xr)        # eq. (31): 1/n of f_x per spring
    s_yz = _pos("lateral_force", lateral_force) / (n * xr)   # eq. (32)-(33)
    pos = spring_positions(radius, angles_deg, per_site)
    K = spring_stiffness_matrix(pos, s_x, s_yz)
    if unit is not None:
        K = K + unit.stiffness / n_units
    rng = np.array([xr, xr, xr, ar, ar, ar])
    w = np.abs(K @ np.diag(rng)).diagonal()
    factors = np.array([K[3, 3] / (radius**2 * s_yz), K[4, 4] / (radius**2 * s_x),
                        K[5, 5] / (radius**2 * s_x)])
    return LargeSensorDesign(s_x, s_yz, float(radius), K, rng,
                             np.array([unit_translation] * 3 + [unit_rotation] * 3),
                             w[:3].copy(), w[3:].copy(), factors)
