"""Spatial analysis of the cylindrical pair in a dynamic environment, eq. (15)-(36) of paper 000.

Stage accelerations ``X_p'', Y_p'', Z_p''``, height ``Z_e''`` relative to the platform, contact
plane at ``alpha`` from ``X_p``, sensor turned by ``beta`` (:mod:`.model`). Fixed slips
(docs/pair.md): ``F_R = F2 cos(beta) - F3 sin(beta) + m a``, ``M_R = M3 cos(beta) + M2 sin(beta)
- m a l_g``, ``a = X'' cos(alpha) + Y'' sin(alpha)``, ``d = mu R - M_R / F_R``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from forceobs.sensors.pair.model import PairGeometry, broadcast_acceleration
from forceobs.sensors.pair.static import (
    as_readings,
    broadcast_series,
    contact_forces,
    d_value,
    sense_from_moments,
)


def resultant(F2: Any, F3: Any, M2: Any, M3: Any, cb: Any, sb: Any, inertia: Any, l_g: float
              ) -> tuple[Any, Any]:
    """``F_R`` (N) and ``M_R`` (N m) on the contact plane, eq. (35)-(36) with the slips fixed, on
    floats or arrays: ``cb, sb`` cos and sin of beta, ``inertia`` the tool's ``m a`` along ``n``."""
    F_R = F2 * cb - F3 * sb + inertia                   # eq. (35)
    M_R = M3 * cb + M2 * sb - inertia * l_g             # eq. (36)
    return F_R, M_R


def lateral_acceleration(acc: ArrayLike | None, alpha: ArrayLike, n: int) -> np.ndarray:
    """``X'' cos(alpha) + Y'' sin(alpha)`` (N,) from world accelerations (3,) / (N, 3), m/s^2."""
    a = broadcast_acceleration("platform_acc", acc, n)
    al = broadcast_series("alpha", alpha, n)
    return a[:, 0] * np.cos(al) + a[:, 1] * np.sin(al)


def in_plane_force(reading: np.ndarray, beta: ArrayLike) -> np.ndarray:
    """``F2 cos(beta) - F3 sin(beta)``: the sensor force along the contact-plane lateral ``n``."""
    w = as_readings(reading)
    be = broadcast_series("beta", beta, len(w))
    return w[:, 1] * np.cos(be) - w[:, 2] * np.sin(be)


def forces_spatial(reading: ArrayLike, geometry: PairGeometry, *, theta: ArrayLike = 0.0,
                   alpha: ArrayLike = 0.0, beta: ArrayLike = 0.0,
                   platform_acc: ArrayLike | None = None, ee_z_acc: ArrayLike = 0.0
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Contact forces ``f_a, f_b`` in N, (N,) each, in a dynamic environment (eq. 15-16; 17-18).

    Angles in rad (scalars or (N,)); ``platform_acc`` ``(X_p'', Y_p'', Z_p'')`` world, (3,) or
    (N, 3); ``ee_z_acc`` ``Z_e''`` relative to the platform, m/s^2.
    """
    w = as_readings(reading)
    n = len(w)
    th = broadcast_series("theta", theta, n)
    a_lat = lateral_acceleration(platform_acc, alpha, n)
    zp = broadcast_acceleration("platform_acc", platform_acc, n)[:, 2]
    ze = broadcast_series("ee_z_acc", ee_z_acc, n)
    m, g = geometry.m, geometry.g
    return contact_forces(in_plane_force(w, beta), w[:, 0], np.sin(th), np.cos(th),  # (15)-(16)
                          geometry.mu, m * a_lat, m * (g + zp + ze))


def moments_spatial(f_a: ArrayLike, f_b: ArrayLike, geometry: PairGeometry, *,
                    beta: ArrayLike = 0.0, spin: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Moments ``(M1, M2, M3)`` computed for ``+theta`` and ``-theta`` by eq. (19) / (23).

    ``sum r x F`` over the normal force, the sliding friction ``mu f`` (down) and the tangential
    friction ``mu f`` of the axial rotation (sign ``spin``; the paper's eq. 20-26 are ``spin=1``),
    with ``theta ~ 0`` (contact points at depths ``l_t``, ``l_t + l_w`` on the sensor axis), in
    sensor axes.

    Returns:
        ``plus``, ``minus``: (N, 3) in N m.
    """
    fa = np.atleast_1d(np.asarray(f_a, float))
    fb = np.atleast_1d(np.asarray(f_b, float))
    n = max(len(fa), len(fb))
    fa, fb = np.broadcast_to(fa, (n,)), np.broadcast_to(fb, (n,))
    be = broadcast_series("beta", beta, n)
    # sensor axes: e1 = (1,0,0); contact-plane lateral n and normal m (eq. 35-36)
    nv = np.stack([np.zeros(n), np.cos(be), -np.sin(be)], axis=-1)
    mv = np.stack([np.zeros(n), np.sin(be), np.cos(be)], axis=-1)
    e1 = np.array([1.0, 0.0, 0.0])
    mu, R = geometry.mu, geometry.R
    near, far = geometry.l_t, geometry.l_t + geometry.l_w
    # r x F per unit contact force for A (side -1) and B (side +1), at both edges; F is linear
    # in f, so one cross product (4, n, 3) serves eq. (19) and eq. (23)
    side = np.array([-1.0, 1.0, -1.0, 1.0])[:, None, None]
    depth = np.array([near, far, far, near])[:, None, None]     # (A, B) for +theta, then -theta
    r = -depth * e1 + side * R * nv
    unit = side * nv - mu * e1 - side * spin * mu * mv           # tangential: +A, -B
    lever = np.cross(r, unit)
    plus = fa[:, None] * lever[0] + fb[:, None] * lever[1]      # eq. (19)
    minus = fa[:, None] * lever[2] + fb[:, None] * lever[3]     # eq. (23)
    return plus, minus


def sense_moments_spatial(reading: ArrayLike, f_a: ArrayLike, f_b: ArrayLike,
                          geometry: PairGeometry, *, alpha: ArrayLike = 0.0, beta: ArrayLike = 0.0,
                          platform_acc: ArrayLike | None = None, spin: float = 1.0
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The moments :func:`sense_spatial` compares: measured ``M2, M3`` without the tool's inertia
    moment, and eq. (21)-(22) / (25)-(26) for ``+theta`` / ``-theta``; each (N, 2), N m."""
    w = as_readings(reading)
    n = len(w)
    be = broadcast_series("beta", beta, n)
    inertial = geometry.m * lateral_acceleration(platform_acc, alpha, n) * geometry.l_g
    measured = w[:, 4:6] - inertial[:, None] * np.stack([np.sin(be), np.cos(be)], axis=-1)
    plus, minus = moments_spatial(f_a, f_b, geometry, beta=be, spin=spin)
    return measured, plus[:, 1:], minus[:, 1:]


def sense_spatial(reading: ArrayLike, f_a: ArrayLike, f_b: ArrayLike, geometry: PairGeometry, *,
                  alpha: ArrayLike = 0.0, beta: ArrayLike = 0.0,
                  platform_acc: ArrayLike | None = None, spin: float = 1.0,
                  min_separation: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """Sense of theta from the measured ``M2, M3`` against eq. (21)-(22) and (25)-(26) (eq. 27-30).

    The moment of the tool's inertia ``m a l_g`` about the contact-plane normal (the term of
    eq. 36) is removed from the measured moments first; with ``platform_acc=None`` nothing is
    removed, as in the paper. Fails (sense 0, ``identifiable`` False) when the computed moments
    for both senses coincide, i.e. ``f_a = -f_b`` (eq. 31-33).
    """
    measured, plus, minus = sense_moments_spatial(reading, f_a, f_b, geometry, alpha=alpha,
                                                  beta=beta, platform_acc=platform_acc, spin=spin)
    sep = np.linalg.norm(plus - minus, axis=1)
    return sense_from_moments(measured, plus, minus, sep, min_separation=min_separation)


def resultant_spatial(reading: ArrayLike, geometry: PairGeometry, *, alpha: ArrayLike = 0.0,
                      beta: ArrayLike = 0.0, platform_acc: ArrayLike | None = None
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Resultant contact force ``F_R`` (N) and its moment ``M_R`` (N m) on the contact plane.

    Eq. (35)-(36) with the slips fixed (module docstring): ``F_R = F2 cos b - F3 sin b + m a``,
    ``M_R = M3 cos b + M2 sin b - m a l_g``.
    """
    w = as_readings(reading)
    n = len(w)
    be = broadcast_series("beta", beta, n)
    a_lat = lateral_acceleration(platform_acc, alpha, n)
    return resultant(w[:, 1], w[:, 2], w[:, 4], w[:, 5], np.cos(be), np.sin(be),
                     geometry.m * a_lat, geometry.l_g)


def d_value_spatial(F_R: np.ndarray, M_R: np.ndarray, geometry: PairGeometry, *,
                    min_force: float = 1e-9) -> np.ndarray:
    """``d = mu R - M_R / F_R`` (eq. 34, sign as eq. 12); NaN where ``|F_R| <= min_force``."""
    return d_value(F_R, M_R, geometry, min_force=min_force)   # eq. (34)
