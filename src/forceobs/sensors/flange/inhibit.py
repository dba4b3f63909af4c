"""Inhibition of the evasive motion in point-surface contact (paper 002, eq. 28-30).

The desired pose is pulled back towards ``T_r`` by ``delta`` in what the sensor cannot observe:
orientation (eq. 28; eq. 30 also removes the rotational deflection) and position along the
surface (eq. 29). Rotations as ``log3(R_r^T R)``, positions in reference-frame coordinates.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from forceobs.errors import InvalidParameter


def _check(name: str, v: float) -> float:
    if not np.isfinite(v) or v <= 0:
        raise InvalidParameter(name, v, "must be a positive finite number")
    return float(v)


def inhibition_weight(delta: float, residual: float, limit: float) -> float:
    """``w = delta (1 - residual / limit)`` inside the band ``residual < limit``, else 0.

    The desired pose keeps ``1 - w`` of its deviation from the reference (eq. 28-30).
    """
    limit = _check("limit", limit)
    if not 0.0 <= delta <= 1.0:
        raise InvalidParameter("delta", delta, "must lie in [0, 1]")
    if not np.isfinite(residual) or residual >= limit:
        return 0.0
    return float(delta * (1.0 - residual / limit))


def inhibit_rotation(desired: np.ndarray, reference: np.ndarray, delta: float,
                     phi_measured: np.ndarray, phi_predicted: np.ndarray, phi_1: float, *,
                     nominal: bool = False, tcp_rotation: np.ndarray | None = None) -> np.ndarray:
    """Revised desired orientation (3, 3), world (eq. 28, or eq. 30 with ``nominal=True``).

    Args:
        desired, reference: ``R_d`` from eq. (7); ``R_r``, the programmed orientation.
        delta: Point-surface factor in [0, 1].
        phi_measured, phi_predicted: ``a_phi_a'`` measured and ``phi_0`` of eq. (25)-(27), rad,
            TCP axes; ``phi_1``: band (rad) around ``phi_0`` taken as point-surface contact.
        nominal: Eq. (30): the real tool (not the virtual TCP) reaches the reference orientation.
        tcp_rotation: ``R_a`` (world) for eq. (30); default ``R_r``.
    """
    R_d, R_r = np.asarray(desired, float), np.asarray(reference, float)
    phi_m = np.asarray(phi_measured, float)
    res = float(np.linalg.norm(phi_m - np.asarray(phi_predicted, float)))
    w = inhibition_weight(delta, res, phi_1)
    e = pin.log3(R_r.T @ R_d) * (1.0 - w)
    if nominal and w > 0.0:
        R_a = R_r if tcp_rotation is None else np.asarray(tcp_rotation, float)
        e = e - (R_r.T @ R_a @ phi_m) * w
    return R_r @ pin.exp3(e)


def inhibit_translation(desired: np.ndarray, reference: np.ndarray, reference_rotation: np.ndarray,
                        delta: float, lateral_deflection: Sequence[float], x_1: float,
                        axes: Sequence[int] = (0, 1)) -> np.ndarray:
    """Revised desired position (3,) in m, world (eq. 29).

    Args:
        desired, reference: ``p_d`` from eq. (7) and ``p_r``, m.
        reference_rotation: ``R_r``; ``axes`` (default x, y) are its columns along the surface.
        delta: Point-surface factor in [0, 1].
        lateral_deflection: ``s_x_s'``, ``s_y_s'`` (m), zero without lateral force; ``x_1``: the
            band (m) taken as no lateral force.
    """
    p_d, p_r = np.asarray(desired, float), np.asarray(reference, float)
    R_r = np.asarray(reference_rotation, float)
    lat = float(np.linalg.norm(np.asarray(lateral_deflection, float)))
    w = inhibition_weight(delta, lat, x_1)
    e = R_r.T @ (p_d - p_r)
    idx = list(axes)
    e[idx] *= 1.0 - w
    return p_r + R_r @ e
