"""What a residual cannot be trusted for, in forces (docs/observer.md, "ghost force" and bands).

:func:`ghost_figure` (the one ghost-force definition: RMS ``|f|`` of a contact-free estimate
where a joint is faster than :data:`MOVING_SPEED` and the condition below :data:`MAX_CONDITION`),
:func:`force_bound` (``sum_j |P_ij| b_j``), :func:`force_noise_rms`
(``sqrt(sum_ij P_ij^2 sigma_j^2)``) and :func:`force_band`, with ``P e_j`` the estimate of a unit
residual on joint ``j`` (:class:`~forceobs.observers.wrench.WrenchEstimator`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forceobs.errors import InvalidParameter
from forceobs.observers.wrench import WrenchEstimate, WrenchEstimator

#: Samples whose Jacobian condition number is at or above this are left out of ghost figures.
MAX_CONDITION = 20.0
#: The arm moves when a joint is faster than this, rad/s (the ghost figure's mask).
MOVING_SPEED = 0.01
PHASES = ("moving", "standstill")


@dataclass(frozen=True)
class GhostFigure:
    """A ghost force with the samples it is taken over.

    Attributes:
        value: RMS of ``|f|`` in N over the samples of the mask (NaN when none).
        samples: Samples in the mask.
        total: Samples of the estimate.
        phase: ``moving`` (a joint faster than ``moving_speed``) or ``standstill`` (none).
        frame: Frame of the force.
        singular: Samples of the phase left out for a condition at or above ``max_condition``.
        worst_condition: Smallest condition of the phase's samples (how far from observable a
            stretch is when none qualifies).
    """

    value: float
    samples: int
    total: int
    phase: str
    frame: str = ""
    singular: int = 0
    worst_condition: float = float("nan")
    moving_speed: float = MOVING_SPEED
    max_condition: float = MAX_CONDITION

    @property
    def mask_text(self) -> str:
        """The mask in words."""
        what = (f"moving: a joint faster than {self.moving_speed:g} rad/s" if
                self.phase == "moving" else f"standstill: no joint faster than "
                f"{self.moving_speed:g} rad/s")
        return f"{what}; Jacobian condition < {self.max_condition:g}"

    def text(self) -> str:
        """``9.17 N RMS |f| at tool0 over 3632 of 5347 samples (moving: ...)``, or why none."""
        at = f" at {self.frame}" if self.frame else ""
        if self.samples == 0:
            if self.singular:
                return (f"no ghost figure{at}: all {self.singular} {self.phase} samples are near a "
                        f"singular pose (condition >= {self.worst_condition:.3g}, limit "
                        f"{self.max_condition:g}): the force is not observable there")
            return f"no ghost figure{at}: no {self.phase} sample ({self.mask_text})"
        return (f"{self.value:.3g} N RMS |f|{at} over {self.samples} of {self.total} samples "
                f"({self.mask_text})")


def ghost_mask(v: np.ndarray, condition: np.ndarray, phase: str = "moving",
               moving_speed: float = MOVING_SPEED, max_condition: float = MAX_CONDITION
               ) -> np.ndarray:
    """The samples (N,) of a ghost figure: the ``phase`` (module docstring), observable."""
    if phase not in PHASES:
        raise InvalidParameter("phase", phase, f"use one of {', '.join(PHASES)}")
    moving = np.abs(np.asarray(v, float)).max(axis=1) > moving_speed
    return (moving if phase == "moving" else ~moving) & (np.asarray(condition) < max_condition)


def settled_samples(t: np.ndarray, gain: np.ndarray | float,
                    contact: np.ndarray | None = None) -> np.ndarray:
    """The samples a ghost figure counts: after the residual's start-up (three time constants of
    the slowest gain, at most half the log) and, when the log has the truth, without contact."""
    t = np.asarray(t, float)
    settle = min(3.0 / float(np.min(gain)), 0.5 * (t[-1] - t[0]))
    use = t >= t[0] + settle
    if contact is not None:
        use &= ~np.asarray(contact, bool)
    return use


def ghost_figure(est: WrenchEstimate, v: np.ndarray, phase: str = "moving",
                 mask: np.ndarray | None = None, *, moving_speed: float = MOVING_SPEED,
                 max_condition: float = MAX_CONDITION) -> GhostFigure:
    """The ghost force of a contact-free estimate (module docstring).

    Args:
        est: The estimate (force first in ``values``) and its condition numbers.
        v: Joint velocities of the same samples, rad/s (N, nv).
        phase: ``moving`` or ``standstill``.
        mask: Samples that may count at all (e.g. the contact-free stretch after start-up).
    """
    cond = np.asarray(est.condition, float)
    v = np.asarray(v, float)
    if len(v) != len(cond):
        raise InvalidParameter("v", f"{len(v)} samples", f"give the {len(cond)} samples of the "
                               "estimate")
    base = ghost_mask(v, np.zeros_like(cond), phase, moving_speed, np.inf)
    if mask is not None:
        base &= np.asarray(mask, bool)
    ok = base & (cond < max_condition)
    bad = base & ~ok
    f = np.asarray(est.values)[ok, :3]
    value = float(np.sqrt(np.mean(np.sum(f ** 2, axis=1)))) if ok.any() else float("nan")
    return GhostFigure(value, int(ok.sum()), len(cond), phase, est.frame, int(bad.sum()),
                       float(np.min(cond[bad])) if bad.any() else float("nan"),
                       moving_speed, max_condition)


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


def force_band(estimator: WrenchEstimator, q: np.ndarray, bound: np.ndarray | None = None,
               sigma: np.ndarray | None = None, confidence: float = 0.95) -> np.ndarray:
    """Half-width per axis ``(N, m)`` of the estimate for a residual inside ``+- bound``
    (worst case, (N, nv) N m) plus a model error of RMS ``sigma`` per joint ((nv,) N m, taken
    independent between joints, ``z(confidence)`` of them)."""
    from scipy.stats import norm

    q = np.asarray(q, float)
    width = 3 if estimator.components == "force" else 6
    out = np.zeros((len(q), width))
    if bound is not None and np.any(bound):
        out += force_bound(estimator, q, bound)
    if sigma is not None and np.any(sigma):
        sigma = np.asarray(sigma, float)
        if sigma.shape != (estimator.robot.nv,) or not np.isfinite(sigma).all() \
                or (sigma < 0).any():
            raise InvalidParameter("sigma", sigma, f"give {estimator.robot.nv} residual RMS "
                                   "values >= 0 in N m, one per joint")
        maps, _ = _unit_maps(estimator, q)
        z = float(norm.ppf(0.5 * (1.0 + confidence)))
        out += z * np.sqrt(np.einsum("jnm,j->nm", maps ** 2, sigma ** 2))
    return out
