"""Contact wrench at a frame from the joint-space residual (thesis 001, eq. 2.12-2.13).

``w = (J J^T + lambda^2 I)^-1 J r`` solves ``tau_ext = J^T w`` (``w`` in the dual reference:
``LOCAL_WORLD_ALIGNED`` is world axes, moment about the frame origin); ``components="force"``
uses the linear rows only. The condition number of the rows used is reported per sample.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from forceobs.errors import InvalidParameter
from forceobs.model.spatial import reference_name

if TYPE_CHECKING:
    from forceobs.model.robot import Robot

COMPONENTS = ("force", "wrench")


def symmetric_eigenvalues(G: np.ndarray) -> np.ndarray:
    """Eigenvalues (N, m), ascending, of symmetric positive semi-definite matrices ``G (N, m, m)``.

    For ``m = 3`` in closed form (the trigonometric solution of the characteristic cubic,
    vectorised: ~10x faster than LAPACK a matrix), with LAPACK for the matrices whose closed form
    loses digits (smallest eigenvalue below 1e-6 of the largest, or a near double root);
    ``numpy.linalg.eigvalsh`` otherwise. Backward stable: every eigenvalue is within a few
    ``eps`` of the largest, so ``sqrt(hi / lo)`` (the Jacobian condition) is good to about
    ``eps * cond**2`` relative (1e-13 at a condition of 20); a smallest eigenvalue far below
    ``eps * hi`` has no correct digits (nor has that of the rounded ``G`` itself).
    """
    if G.shape[-1] != 3 or len(G) == 0:
        return np.linalg.eigvalsh(G)
    a, b, c = G[:, 0, 0], G[:, 1, 1], G[:, 2, 2]
    d, e, f = G[:, 0, 1], G[:, 1, 2], G[:, 0, 2]
    m = (a + b + c) / 3.0
    a0, b0, c0 = a - m, b - m, c - m
    p = np.sqrt((a0 * a0 + b0 * b0 + c0 * c0 + 2.0 * (d * d + e * e + f * f)) / 6.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        # det((G - m I) / p) / 2, in [-1, 1] up to rounding
        det = (a0 * (b0 * c0 - e * e) - d * (d * c0 - e * f) + f * (d * e - b0 * f))
        r = np.clip(det / (2.0 * p ** 3), -1.0, 1.0)
    phi = np.arccos(r) / 3.0
    hi = m + 2.0 * p * np.cos(phi)
    lo = m + 2.0 * p * np.cos(phi + 2.0 * np.pi / 3.0)
    ev = np.stack([lo, 3.0 * m - hi - lo, hi], axis=1)
    # LAPACK where the closed form loses digits: a tiny smallest eigenvalue, a (near) double
    # root (arccos near +-1 amplifies rounding to sqrt(eps)), or a multiple of the identity
    redo = ~(lo > 1e-6 * hi) | ~(np.abs(r) < 1.0 - 1e-6) | ~(p > 1e-12 * np.abs(m))
    if redo.any():
        ev[redo] = np.linalg.eigvalsh(G[redo])
    return ev


@dataclass
class WrenchEstimate:
    """Contact force or wrench estimated from a residual.

    Attributes:
        values: Force (N, 3) in N or wrench (N, 6) in N, N m, ``[fx, fy, fz, mx, my, mz]``.
        condition: Condition number of the Jacobian rows used, (N,); large = poorly observable.
        frame: Contact frame name.
        reference: ``world``, ``local`` or ``local_world_aligned``.
        components: ``force`` or ``wrench``.
        settings: What produced the estimate.
    """

    values: np.ndarray
    condition: np.ndarray
    frame: str
    reference: str
    components: str
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def force(self) -> np.ndarray:
        """The force part (N, 3) in N."""
        return self.values[:, :3]


class WrenchEstimator:
    """Maps residuals to a contact force/wrench at one frame (per sample or batched).

    Args:
        robot: The model giving the frame Jacobians.
        frame: Contact frame name (default: the robot's tool frame).
        components: ``force`` (3) or ``wrench`` (6).
        reference: Pinocchio reference of the result (default ``local_world_aligned``).
        damping: Damping ``lambda`` of the pseudo-inverse (0 = Moore-Penrose, eq. 2.13).
    """

    def __init__(self, robot: Robot, frame: str | None = None, *, components: str = "force",
                 reference: str = "local_world_aligned", damping: float = 0.0) -> None:
        if components not in COMPONENTS:
            raise InvalidParameter("components", components,
                                   f"use one of {', '.join(COMPONENTS)}")
        if not (np.isfinite(damping) and damping >= 0):
            raise InvalidParameter("damping", damping, "must be a finite number >= 0")
        self.robot = robot
        self.frame_id = robot.frame_id(frame)
        self.frame = robot.model.frames[self.frame_id].name
        if robot.model.frames[self.frame_id].parentJoint == 0:
            raise InvalidParameter("frame", self.frame, "is fixed to the base: no joint moves "
                                   "it, so no force there shows in the joint torques; give a "
                                   "frame on a moving link (the tool frame)")
        self.components = components
        self.reference = reference_name(reference)
        self.damping = float(damping)
        # forces are the same vector at any point: take the frame-origin Jacobian in world axes
        world_force = components == "force" and self.reference == "world"
        self._jac_ref = "local_world_aligned" if world_force else self.reference

    def _rows(self, J: np.ndarray) -> np.ndarray:
        return J[..., :3, :] if self.components == "force" else J

    def jacobians(self, Q: np.ndarray) -> np.ndarray:
        """Jacobian rows used, shape (N, 3 or 6, nv)."""
        J = self.robot.dynamics.frame_jacobian_batch(Q, self.frame_id, self._jac_ref)
        return self._rows(J)

    def solve(self, J: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Wrenches (N, m) and condition numbers (N,) from Jacobian rows (N, m, nv), residuals."""
        G = J @ np.swapaxes(J, -1, -2)
        m = G.shape[-1]
        # singular values of J are the square roots of the eigenvalues of J J^T (m x m, small)
        ev = symmetric_eigenvalues(G)
        with np.errstate(divide="ignore", invalid="ignore"):
            cond = np.where(ev[:, 0] > 1e-300, np.sqrt(ev[:, -1] / np.maximum(ev[:, 0], 1e-300)),
                            np.inf)
        if self.damping > 0:
            G += (self.damping ** 2) * np.eye(m)
        Jr = np.einsum("nij,nj->ni", J, R)
        try:
            w = np.linalg.solve(G, Jr[..., None])[..., 0]
        except np.linalg.LinAlgError:
            w = np.einsum("nij,nj->ni", np.linalg.pinv(J.transpose(0, 2, 1)), R)
        return w, cond

    def __call__(self, q: np.ndarray, residual: np.ndarray) -> np.ndarray:
        """Force (3,) or wrench (6,) for one configuration and residual."""
        w, _ = self.solve(self.jacobians(np.asarray(q, float)[None]),
                          np.asarray(residual, float)[None])
        return w[0]

    @property
    def width(self) -> int:
        """Components of the result: 3 (force) or 6 (wrench)."""
        return 3 if self.components == "force" else 6

    def batch(self, Q: np.ndarray, R: np.ndarray, *, chunk: int = 65536) -> WrenchEstimate:
        """Estimate over a series ``Q (N, nq)``, ``R (N, nv)``.

        The Jacobians are formed ``chunk`` samples at a time: memory O(N m) for the result and
        O(chunk m nv) for the work, never (N, 6, nv).
        """
        Q = np.asarray(Q, float)
        R = np.asarray(R, float)
        if R.ndim != 2 or R.shape != (len(Q), self.robot.nv):
            raise InvalidParameter("residual", R.shape, f"needs shape ({len(Q)}, {self.robot.nv})")
        n = len(Q)
        w = np.empty((n, self.width))
        cond = np.empty(n)
        for s in range(0, n, max(1, int(chunk))):
            e = min(n, s + int(chunk))
            w[s:e], cond[s:e] = self.solve(self.jacobians(Q[s:e]), R[s:e])
        return WrenchEstimate(w, cond, self.frame, self.reference, self.components,
                              {"damping": self.damping})


def estimate_wrench(robot: Robot, q: np.ndarray, residual: np.ndarray, frame: str | None = None,
                    *, components: str = "force", reference: str = "local_world_aligned",
                    damping: float = 0.0) -> WrenchEstimate:
    """Contact force/wrench at ``frame`` from residuals (N, nv) in N m (:class:`WrenchEstimator`).

    ``components``: ``force`` or ``wrench``; ``reference``: ``world``, ``local`` or
    ``local_world_aligned`` (default); ``damping``: pseudo-inverse damping (0 = Moore-Penrose).
    """
    return WrenchEstimator(robot, frame, components=components, reference=reference,
                           damping=damping).batch(q, residual)
