"""Planar analysis of the cylindrical pair in a static environment, eq. (1)-(14) of paper 000.

Force-based approach (sec. 2, eq. 1-8: ``f_a, f_b`` and the sense, failing at ``f_a = -f_b``)
and d_value approach (sec. 3, eq. 9-14). With the readings of :mod:`.model`, eq. (5)-(6) hold
as printed and eq. (11)-(12) need ``M3 -> -M3``: ``d = mu R - M3 / F2`` (docs/pair.md).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from forceobs.errors import InvalidParameter
from forceobs.sensors.pair.model import PairGeometry


def as_readings(reading: ArrayLike, name: str = "reading") -> np.ndarray:
    """Validate F/T readings: (6,) or (N, 6), finite; returns (N, 6) floats."""
    a = np.asarray(reading, dtype=float)
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != 6:
        raise InvalidParameter(name, a.shape,
                               "give F/T readings [F1,F2,F3,M1,M2,M3] of shape (6,) or (N, 6)")
    bad = ~np.isfinite(a).all(axis=1)
    if bad.any():
        raise InvalidParameter(name, f"NaN at row {int(np.argmax(bad))}",
                               "drop or fill non-finite samples before estimating")
    return a


def broadcast_series(name: str, value: ArrayLike, n: int) -> np.ndarray:
    """A per-sample quantity given as a scalar or a series of length ``n``, as (n,) floats.

    Raises:
        InvalidParameter: Another length or shape, or a NaN/inf; the message names ``name``.
    """
    a = np.atleast_1d(np.asarray(value, dtype=float))
    if a.ndim != 1 or len(a) not in (1, n):
        raise InvalidParameter(name, a.shape, f"give a scalar or a series of length {n}")
    if not np.isfinite(a).all():
        raise InvalidParameter(name, "NaN", f"{name} must be finite")
    return np.broadcast_to(a, (n,)).astype(float)


def contact_forces(F_n: Any, F1: Any, s: Any, c: Any, mu: Any, inertia: Any, load: Any
                   ) -> tuple[Any, Any]:
    """``f_a, f_b`` (N) of eq. (1)-(2) / (15)-(16), on floats or arrays alike: ``F_n`` the sensor
    force along the contact-plane lateral (``F2`` in the plane), ``F1`` along the sleeve,
    ``s, c`` sin and cos of the tilt, ``mu`` signed by the motion, ``inertia`` the tool's
    ``m a`` along ``n`` (0 in the static case), ``load`` ``m (g + Z'')``."""
    f_a = (F_n * (s - mu * c) - F1 * (c + mu * s) - mu * inertia - load) / (2 * mu)
    f_b = (F_n * (s + mu * c) - F1 * (c - mu * s) + mu * inertia - load) / (2 * mu)
    return f_a, f_b


def sense_moments(f_a: Any, f_b: Any, l_t: float, l_w: float, muR: Any) -> tuple[Any, Any]:
    """``M3`` (N m) computed for a positive and a negative misalignment, eq. (5)-(6), on floats or
    arrays; ``muR`` is ``mu R`` signed by the motion."""
    plus = f_a * l_t - f_b * (l_t + l_w) - muR * (f_a - f_b)        # eq. (5)
    minus = f_a * (l_t + l_w) - f_b * l_t - muR * (f_a - f_b)       # eq. (6)
    return plus, minus


def line_of_action(F_R: Any, M_R: Any, muR: Any) -> Any:
    """``d = mu R - M_R / F_R`` (m), eq. (12) / (34) with this package's sign of the moment."""
    return muR - M_R / F_R


def split_two_point(lateral: Any, moment: Any, d_a: Any, d_b: Any, s: Any, c: Any, mu: Any,
                    R: float) -> tuple[Any, Any]:
    """Two-point contact forces without the friction coefficient's weight (ours): from the force
    along ``n`` (``f_b - f_a``) and the moment about ``m`` with contacts at depths ``d_a, d_b``;
    on floats or arrays, not clipped (:func:`forces_mu_free`)."""
    A_a = d_a * c - mu * d_a * s - R * s - mu * R * c
    A_b = -d_b * c - mu * d_b * s - R * s + mu * R * c
    det = A_a + A_b                       # lateral = f_b - f_a, moment = A_a f_a + A_b f_b
    return (moment - A_b * lateral) / det, (moment + A_a * lateral) / det


def forces_planar(reading: ArrayLike, geometry: PairGeometry, *, theta: ArrayLike = 0.0,
                  z_acc: ArrayLike = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Contact forces from ``F1, F2`` (eq. 1-2; with ``theta = 0`` exactly eq. 3-4).

    Args:
        reading: F/T readings (N, 6) or (6,).
        geometry: The pair (``mu``, ``m``, ``g`` are used).
        theta: Misalignment in rad (scalar or (N,)); 0 is the paper's ``theta ~ 0`` (eq. 3-4).
        z_acc: End-effector acceleration along ``Z``, ``Z_e''`` in m/s^2 (scalar or (N,)).

    Returns:
        ``f_a, f_b`` in N, each (N,).
    """
    w = as_readings(reading)
    n = len(w)
    th = broadcast_series("theta", theta, n)
    za = broadcast_series("z_acc", z_acc, n)
    m, g = geometry.m, geometry.g
    return contact_forces(w[:, 1], w[:, 0], np.sin(th), np.cos(th), geometry.mu, 0.0,
                          m * (g + za))                                      # eq. (1)-(4)


def moments_planar(f_a: ArrayLike, f_b: ArrayLike, geometry: PairGeometry
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Moments ``M3`` expected for a positive and a negative misalignment (eq. 5-6), N m."""
    return sense_moments(np.asarray(f_a, float), np.asarray(f_b, float), geometry.l_t,
                         geometry.l_w, geometry.mu * geometry.R)


def sense_from_moments(measured: np.ndarray, plus: np.ndarray, minus: np.ndarray,
                       separation: np.ndarray, *, min_separation: float
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Sense of the misalignment: the sign whose computed moment is closer to the measured one.

    Args:
        measured: Measured moment(s), (N,) or (N, k).
        plus, minus: Computed moments for ``+theta`` / ``-theta``, same shape as ``measured``.
        separation: ``|M(+theta) - M(-theta)|`` per sample (N,), the identifiability margin.
        min_separation: Below this (N m) the senses cannot be told apart (eq. 7-8, 31-33).

    Returns:
        ``sense`` (N,) in {+1, -1, 0} (0: not identifiable) and ``identifiable`` (N,) bools.
    """
    m, p, q = (np.asarray(x, float) for x in (measured, plus, minus))
    if m.ndim == 1:
        m, p, q = m[:, None], p[:, None], q[:, None]
    ep = ((m - p) ** 2).sum(axis=1)
    em = ((m - q) ** 2).sum(axis=1)
    ok = np.asarray(separation, float) > min_separation
    sense = np.where(ep <= em, 1, -1)
    return np.where(ok, sense, 0).astype(int), ok


def sense_planar(reading: ArrayLike, f_a: ArrayLike, f_b: ArrayLike, geometry: PairGeometry, *,
                 min_separation: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """Sense of theta from the measured ``M3`` (eq. 5-8).

    The two computed moments differ by ``(f_a + f_b) l_w``; they coincide (identification fails)
    only for ``f_a = -f_b`` (eq. 8), which is reported as ``identifiable = False``, sense 0.

    Returns:
        ``sense`` (N,) in {+1, -1, 0} and ``identifiable`` (N,).
    """
    w = as_readings(reading)
    plus, minus = moments_planar(f_a, f_b, geometry)
    sep = np.abs(plus - minus)
    return sense_from_moments(w[:, 5], plus, minus, sep, min_separation=min_separation)


def d_value(F_R: ArrayLike, M_R: ArrayLike, geometry: PairGeometry, *, min_force: float = 1e-9,
            motion: ArrayLike = 1.0) -> np.ndarray:
    """``d = mu R - M_R / F_R`` in m (eq. 12, 34 with this package's sign of the moment).

    Samples with ``|F_R| <= min_force`` get NaN (the singularity at null contact, sec. 3);
    decide null contact with :func:`null_contact` instead. ``motion`` (+1 up, -1 down, scalar or
    per sample) signs the friction's moment arm ``mu R``.
    """
    F, M = np.asarray(F_R, float), np.asarray(M_R, float)
    mo = np.broadcast_to(np.asarray(motion, float), F.shape)
    out = np.full(F.shape, np.nan)
    ok = np.abs(F) > min_force
    out[ok] = line_of_action(F[ok], M[ok], mo[ok] * geometry.mu * geometry.R)
    return out


def forces_mu_free(lateral: ArrayLike, moment: ArrayLike, state: ArrayLike, sense: ArrayLike,
                   geometry: PairGeometry, *, sin_theta: ArrayLike = 0.0,
                   cos_theta: ArrayLike = 1.0, motion: ArrayLike = 1.0
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Contact forces ``f_a, f_b`` from the lateral balance, without the friction coefficient.

    Ours, beyond the paper (docs/pair.md): the lateral force is exactly ``f_b - f_a``; for
    two-point contact the moment about ``m``, ``M = f_a (d_a c - mu d_a s - R s - mu R c) + f_b
    (-d_b c - mu d_b s - R s + mu R c)``, is the second equation (``mu`` only in millimetre levers).
    Null gives zeros; two-point without a sense and ambiguous samples are treated as single.

    Args:
        lateral: Contact force along ``n``, world axes, N (N,) (``F_R`` when ``theta = 0``).
        moment: Contact moment about ``m`` at the sensor origin, N m (N,) (``M_R``).
        sense: Misalignment sense (N,), +1/-1 (0: unknown).
        motion: Friction direction, +1 up, -1 down.

    Returns:
        ``f_a, f_b`` in N (N,) each, >= 0.
    """
    L, M = np.asarray(lateral, float), np.asarray(moment, float)
    n = len(L)
    st = np.asarray(state, dtype=str)
    se = np.broadcast_to(np.asarray(sense, float), (n,))
    s = np.broadcast_to(np.asarray(sin_theta, float), (n,))
    c = np.broadcast_to(np.asarray(cos_theta, float), (n,))
    mu = np.broadcast_to(np.asarray(motion, float), (n,)) * geometry.mu
    R, lt, lf = geometry.R, geometry.l_t, geometry.l_t + geometry.l_w
    d_a = np.where(se >= 0, lt, lf)
    d_b = np.where(se >= 0, lf, lt)
    with np.errstate(divide="ignore", invalid="ignore"):
        fa2, fb2 = split_two_point(L, M, d_a, d_b, s, c, mu, R)
    two = (st == "two_point") & (se != 0)
    null = st == "null"
    f_a = np.where(two, fa2, np.where(L < 0, -L, 0.0))
    f_b = np.where(two, fb2, np.where(L > 0, L, 0.0))
    f_a = np.where(null, 0.0, np.clip(f_a, 0.0, None))
    f_b = np.where(null, 0.0, np.clip(f_b, 0.0, None))
    return f_a, f_b


def d_value_planar(reading: ArrayLike, geometry: PairGeometry, *, min_force: float = 1e-9
                   ) -> np.ndarray:
    """d_value, m: distance to the line of action of the resultant contact force (eq. 9-12).

    ``d = mu R - M3 / F2`` (eq. 12 with this package's sign of ``M3``), NaN where
    ``|F2| <= min_force`` (:func:`d_value`).
    """
    w = as_readings(reading)
    return d_value(w[:, 1], w[:, 5], geometry, min_force=min_force)   # eq. (12)


def null_contact(force: np.ndarray, moment: np.ndarray, *, force_band: tuple[float, float],
                 moment_band: tuple[float, float]) -> np.ndarray:
    """Null contact: ``F2`` (``F_R``) and ``M3`` (``M_R``) both inside their bands (eq. 13-14).

    Eq. (14) shows ``M3 = 0`` with ``F2 = 0`` forces ``f_a = f_b = 0``, so no division is needed.
    """
    f, m = np.asarray(force, float), np.asarray(moment, float)
    f_in = (f >= force_band[0]) & (f <= force_band[1])
    return f_in & (m >= moment_band[0]) & (m <= moment_band[1])


def null_ratio(geometry: PairGeometry) -> float:
    """``f_a / f_b`` for which ``M3 = 0`` (eq. 14): never 1, so ``F2 = M3 = 0`` means no contact."""
    muR = geometry.mu * geometry.R
    return (geometry.l_t + geometry.l_w - muR) / (geometry.l_t - muR)
