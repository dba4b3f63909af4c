"""Pneumatic legs under position control, linear about the operating point (paper 003, eq. 1-5).

Pressure (eq. 1), piston (eq. 2, load ``f_leg`` in N along the leg, positive pulling it out),
pressure and mechanical disturbance observers (eq. 3), position controller (eq. 5.b) for the
target response (eq. 4); the plant advanced exactly over each 2.5 ms sample, the controller by
Tustin, sensors optionally quantised like the paper's. Parameters and numbers: docs/stewart.md.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.linalg import expm
from scipy.signal import cont2discrete, tf2ss

from forceobs.errors import InvalidParameter


@dataclass(frozen=True)
class LegParameters:
    """One pneumatic leg and its position control (SI units; paper values).

    Attributes:
        bore, stroke: Cylinder bore and piston stroke, m (31.5 mm, 35 mm).
        p2: Rod-side pressure, Pa (236 kPa; only the operating point).
        Kp, Tp: Static gain valve voltage -> p1, Pa/V, and time constant of p1, s.
        Kv: Static gain piston velocity -> p1 (air compressibility), Pa s/m.
        m, b: Equivalent moving mass, kg, and damping, N s/m.
        Kpn, Tpn, mn, bn: Nominal values the controller and the observers use.
        gp, gk: Bandwidths of the pressure and mechanical disturbance observers, rad/s.
        omega_n, zeta: Target response eq. (4), rad/s (8) and damping ratio (1).
        dt: Sampling period, s (2.5 ms).
        position_resolution, pressure_resolution: m (12.2 um) and Pa (29.4 Pa); 0: exact.
    """

    bore: float = 0.0315
    stroke: float = 0.035
    p2: float = 236e3
    Kp: float = 6.0e4
    Tp: float = 0.012
    Kv: float = 3.7e5
    m: float = 1.0
    b: float = 150.0
    Kpn: float = 5.5e4
    Tpn: float = 0.010
    mn: float = 0.8
    bn: float = 326.0
    gp: float = 150.0
    gk: float = 200.0
    omega_n: float = 8.0
    zeta: float = 1.0
    dt: float = 0.0025
    position_resolution: float = 0.0
    pressure_resolution: float = 0.0

    @property
    def area(self) -> float:
        """Head-side piston area ``A1``, m^2."""
        return float(np.pi * self.bore ** 2 / 4)

    def validate(self) -> None:
        """Raise :class:`InvalidParameter` for a non-physical value."""
        for name, value in asdict(self).items():
            if not np.isfinite(value) or value < 0 or (value == 0 and "resolution" not in name):
                raise InvalidParameter(name, value, "must be a positive finite number (SI units)")
        if self.gp * self.dt > 1.0 or self.gk * self.dt > 1.0:
            raise InvalidParameter("gp/gk", (self.gp, self.gk),
                                   f"observer bandwidths must stay well below 1/dt = "
                                   f"{1 / self.dt:.0f} rad/s")


class _Filter:
    """SISO continuous transfer function, Tustin-discretised, run on a vector of channels."""

    def __init__(self, num: list[float], den: list[float], dt: float, channels: int) -> None:
        numd, dend, _ = cont2discrete((np.atleast_1d(num), np.atleast_1d(den)), dt,
                                      method="bilinear")
        self.A, self.B, self.C, self.D = tf2ss(np.ravel(numd), np.ravel(dend))
        self.x = np.zeros((self.A.shape[0], channels))

    def step(self, u: np.ndarray) -> np.ndarray:
        y = (self.C @ self.x)[0] + self.D[0, 0] * u
        self.x = self.A @ self.x + self.B * u
        return y


class PneumaticLegs:
    """``n`` identical position-controlled pneumatic legs, advanced one sample at a time.

    Args:
        params: Leg and controller parameters.
        n: Number of legs.
    """

    def __init__(self, params: LegParameters | None = None, n: int = 6) -> None:
        self.params = p = params or LegParameters()
        p.validate()
        self.n = n
        A1, dt = p.area, p.dt
        wn, z = p.omega_n, p.zeta
        # plant x = [p1, l, dl/dt], inputs [u, f_leg]; exact ZOH over one sample
        Ac = np.array([[-1 / p.Tp, 0.0, -p.Kv / p.Tp], [0.0, 0.0, 1.0],
                       [A1 / p.m, 0.0, -p.b / p.m]])
        Bc = np.array([[p.Kp / p.Tp, 0.0], [0.0, 0.0], [0.0, 1.0 / p.m]])
        M = np.zeros((5, 5))
        M[:3, :3], M[:3, 3:] = Ac, Bc
        E = expm(M * dt)
        self._Ad, self._Bd = E[:3, :3], E[:3, 3:]
        # eq. (5.b): position controller
        self._C = _Filter([wn ** 2 * p.bn * p.Tpn / A1, wn ** 2 * p.bn / A1], [1.0, 2 * z * wn],
                          dt, n)
        # mechanical disturbance observer, eq. (3): D = Qk (P1 - (mn s + bn) s L / A1)
        gk2 = p.gk ** 2
        qk_den = [1.0, 2 * p.gk, gk2]
        self._Qk = _Filter([gk2], qk_den, dt, n)
        self._Qkm = _Filter([gk2 * p.mn / A1, gk2 * p.bn / A1, 0.0], qk_den, dt, n)
        # pressure disturbance observer: d = Qp (u - (1 + Tpn s) P1 / Kpn)
        self._Qp = _Filter([p.gp], [1.0, p.gp], dt, n)
        self._Qpp = _Filter([p.gp * p.Tpn / p.Kpn, p.gp / p.Kpn], [1.0, p.gp], dt, n)
        self.reset()

    def reset(self) -> None:
        """Legs at rest at ``l = 0`` (deviation from the reference pose), filters empty."""
        self.x = np.zeros((3, self.n))
        self.u = np.zeros(self.n)
        for f in (self._C, self._Qk, self._Qkm, self._Qp, self._Qpp):
            f.x[:] = 0.0

    def _quantise(self, x: np.ndarray, q: float) -> np.ndarray:
        return np.round(x / q) * q if q > 0 else x

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        """Sensor readings ``(l, p1)`` now (deviations, m and Pa), quantised if set."""
        p = self.params
        return (self._quantise(self.x[1], p.position_resolution),
                self._quantise(self.x[0], p.pressure_resolution))

    def step(self, l_ref: np.ndarray, f_leg: np.ndarray) -> None:
        """One sample: read the sensors, compute ``u``, hold it and ``f_leg`` for ``dt``.

        Args:
            l_ref: Reference displacement of each leg (deviation), m, shape (n,).
            f_leg: Applied load along each leg over the sample, N (positive pulls out), (n,).
        """
        p = self.params
        l, p1 = self.measure()
        p_ref = self._C.step(np.asarray(l_ref, float) - l)
        d_mech = self._Qk.step(p1) - self._Qkm.step(l)
        d_pres = self._Qp.step(self.u) - self._Qpp.step(p1)
        self.u = (p_ref + d_mech) / p.Kpn + d_pres
        self.x = self._Ad @ self.x + self._Bd @ np.vstack([self.u, np.asarray(f_leg, float)])

    @property
    def displacement(self) -> np.ndarray:
        """True piston displacement deviations, m, shape (n,)."""
        return self.x[1].copy()

    @property
    def pressure(self) -> np.ndarray:
        """True head-side pressure deviations, Pa, shape (n,)."""
        return self.x[0].copy()


def simulate_legs(l_ref: np.ndarray, f_leg: np.ndarray, params: LegParameters | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Simulate independent legs under given loads.

    Args:
        l_ref: Reference displacements (deviations), m, shape (N, n).
        f_leg: Applied loads along the legs, N (positive pulls out), shape (N, n); sample ``k``
            is held over ``[t_k, t_k + dt)``.
        params: Leg parameters (sampling period ``params.dt``).

    Returns:
        ``(l, p1)``: measured displacements (m) and pressures (Pa) at the sample instants, (N, n).
    """
    l_ref = np.atleast_2d(np.asarray(l_ref, float))
    f_leg = np.atleast_2d(np.asarray(f_leg, float))
    if l_ref.shape != f_leg.shape:
        raise InvalidParameter("f_leg", f_leg.shape, f"must have the shape of l_ref {l_ref.shape}")
    legs = PneumaticLegs(params, l_ref.shape[1])
    out_l = np.empty_like(l_ref)
    out_p = np.empty_like(l_ref)
    for k in range(len(l_ref)):
        out_l[k], out_p[k] = legs.measure()
        legs.step(l_ref[k], f_leg[k])
    return out_l, out_p
