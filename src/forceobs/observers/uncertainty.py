"""What a residual cannot be trusted for, in forces: ghost force, bounds and noise at a frame.

- :func:`ghost_force`: RMS of ``|f|`` over the samples of a contact-free estimate whose Jacobian
  condition is below a limit (20 by default): the force the observer "sees" where there is
  none, the figure of merit of a model on a real log.
- :func:`force_bound`: a per-sample, per-joint residual band ``+- b_j`` (e.g. the Coulomb level
  of a joint at standstill, :class:`~forceobs.friction.law.Deadband`) mapped to a worst-case band
  per force axis, ``sum_j |P_ij| b_j`` with ``P`` the estimator's (pseudo-)inverse.
- :func:`force_noise_rms`: independent per-joint residual noise ``sigma_j`` mapped to the RMS of
  the force noise, ``sqrt(sum_ij P_ij^2 sigma_j^2)`` per sample.

The map ``P`` is never formed twice: the estimator is linear in the residual, so ``P e_j`` is the
estimate of a unit residual on joint ``j`` (:class:`~forceobs.observers.wrench.WrenchEstimator`).
"""

from __future__ import annotations

import numpy as np

from forceobs.errors import InvalidParameter
from forceobs.observers.wrench import WrenchEstimate, WrenchEstimator

#: Samples whose Jacobian condition number is at or above this are left out of ghost figures.
MAX_CONDITION = 20.0


def ghost_force(est: WrenchEstimate, mask: np.ndarray | None = None,
                max_condition: float = MAX_CONDITION) -> float:
    """RMS of ``|f|`` in N over samples with condition below ``max_condition`` (and ``mask``).

    Returns NaN when no sample qualifies.
    """
    ok = np.asarray(est.condition) < max_condition
    if mask is not None:
        ok &= np.asarray(mask, bool)
    if not ok.any():
        return float("nan")
    f = np.asarray(est.values)[ok, :3]
    return float(np.sqrt(np.mean(np.sum(f ** 2, axis=1))))


def _unit_maps(estimator: WrenchEstimator, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``P e_j`` for every joint, shape (nv, N, m), and the condition numbers (N,)."""
    J = estimator.jacobians(np.asarray(q, float))
    n, nv = len(J), estimator.robot.nv
    maps = np.empty((nv, n, J.shape[1]))
    cond = np.empty(n)
    for j in range(nv):
        e = np.zeros((n, nv))
        e[:, j] = 1.0
        maps[j], cond = estimator.solve(J, e)
    return maps, cond


def force_bound(estimator: WrenchEstimator, q: np.ndarray, band: np.ndarray) -> np.ndarray:
    """Worst-case half-width per axis ``(N, m)`` of the estimate for residuals in ``+- band``.

    Args:
        estimator: The estimator of the force/wrench (frame, components, reference, damping).
        q: Joint positions (N, nq).
        band: Residual half-widths in N m, (N, nv) (or (nv,) for all samples).
    """
    q = np.asarray(q, float)
    band = np.broadcast_to(np.asarray(band, float), (len(q), estimator.robot.nv))
    if (band < 0).any():
        raise InvalidParameter("band", "negative", "residual half-widths must be >= 0")
    if not band.any():
        return np.zeros((len(q), 3 if estimator.components == "force" else 6))
    maps, _ = _unit_maps(estimator, q)
    return np.einsum("jnm,nj->nm", np.abs(maps), band)


def force_noise_rms(estimator: WrenchEstimator, q: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """RMS of ``|f|`` (N,) from independent residual noise ``sigma (nv,)`` N m on each joint."""
    sigma = np.asarray(sigma, float)
    maps, _ = _unit_maps(estimator, np.asarray(q, float))
    f2 = np.einsum("jnm,j->n", maps[..., :3] ** 2, sigma ** 2)
    return np.sqrt(f2)
