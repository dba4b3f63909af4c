"""Rigid-body dynamics and frame kinematics of a :class:`~forceobs.Robot`, per sample and batched.

Equation of motion (SI units, DESIGN.md):
``M(q) qdd + C(q, qd) qd + g(q) = tau + tau_ext - tau_f(qd)``, with ``tau_ext = J(q)^T w_ext``.

The batched calls take ``Q (N, nq)`` and ``V (N, nv)`` and run the RNEA terms in C++ over the whole
series (``pinocchio.rneaInParallel``); only the Coriolis matrix needs one Pinocchio call a sample.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from .errors import InvalidParameter

if TYPE_CHECKING:
    from .robot import Robot

REFERENCES = {
    "world": pin.ReferenceFrame.WORLD,
    "local": pin.ReferenceFrame.LOCAL,
    "local_world_aligned": pin.ReferenceFrame.LOCAL_WORLD_ALIGNED,
}


def reference_frame(ref: str | pin.ReferenceFrame) -> pin.ReferenceFrame:
    """Pinocchio reference frame from ``world``/``local``/``local_world_aligned`` or the enum."""
    if isinstance(ref, pin.ReferenceFrame):
        return ref
    try:
        return REFERENCES[str(ref).lower()]
    except KeyError:
        raise InvalidParameter("reference", ref, f"use one of {', '.join(REFERENCES)}") from None


def reference_name(ref: str | pin.ReferenceFrame) -> str:
    """Lower-case name (``world``, ``local``, ``local_world_aligned``) of a reference frame."""
    r = reference_frame(ref)
    return next(k for k, v in REFERENCES.items() if v == r)


_THREADS = max(1, min(2, os.cpu_count() or 1))


class Dynamics:
    """Dynamics and kinematics of one robot (reached as ``robot.dynamics``).

    Single-sample methods take ``q (nq,)``, ``v (nv,)``; the ``*_batch`` methods take time series
    ``Q (N, nq)``, ``V (N, nv)`` and return arrays with a leading ``N`` axis.
    """

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.model = robot.model
        self.data = self.model.createData()
        self._pools: dict[bool, pin.ModelPool] = {}

    # ---------------------------------------------------------------- single sample
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia ``M(q)`` in kg m^2, shape (nv, nv), symmetric."""
        M = pin.crba(self.model, self.data, np.asarray(q, float))
        return np.triu(M) + np.triu(M, 1).T

    def coriolis_matrix(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Coriolis matrix ``C(q, v)`` with ``dM/dt = C + C^T``, shape (nv, nv)."""
        return pin.computeCoriolisMatrix(self.model, self.data, np.asarray(q, float),
                                         np.asarray(v, float)).copy()

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Generalized gravity ``g(q)`` in N m, shape (nv,)."""
        return pin.computeGeneralizedGravity(self.model, self.data, np.asarray(q, float)).copy()

    def coriolis_transpose_v(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``C(q, v)^T v`` in N m (the term of the momentum dynamics), shape (nv,)."""
        return self.coriolis_matrix(q, v).T @ np.asarray(v, float)

    def nonlinear_effects(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``C(q, v) v + g(q)`` in N m, shape (nv,)."""
        return pin.nonLinearEffects(self.model, self.data, np.asarray(q, float),
                                    np.asarray(v, float)).copy()

    def inverse_dynamics(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """``M a + C v + g`` in N m (RNEA), shape (nv,)."""
        return pin.rnea(self.model, self.data, np.asarray(q, float), np.asarray(v, float),
                        np.asarray(a, float)).copy()

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Joint accelerations in rad/s^2 for the total joint torque ``tau`` (ABA), shape (nv,)."""
        return pin.aba(self.model, self.data, np.asarray(q, float), np.asarray(v, float),
                       np.asarray(tau, float)).copy()

    def frame_placement(self, q: np.ndarray, frame: str | int | None = None) -> pin.SE3:
        """World placement ``oMf`` of a frame (default: the tool frame)."""
        fid = self.robot.frame_id(frame)
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, float))
        return pin.SE3(self.data.oMf[fid])

    def frame_jacobian(self, q: np.ndarray, frame: str | int | None = None,
                       reference: str | pin.ReferenceFrame = "local_world_aligned") -> np.ndarray:
        """Frame Jacobian (rows ``[v; omega]``) in the given reference, shape (6, nv)."""
        fid = self.robot.frame_id(frame)
        return pin.computeFrameJacobian(self.model, self.data, np.asarray(q, float), fid,
                                        reference_frame(reference)).copy()

    def frame_velocity(self, q: np.ndarray, v: np.ndarray, frame: str | int | None = None,
                       reference: str | pin.ReferenceFrame = "local_world_aligned") -> np.ndarray:
        """Spatial velocity ``[v; omega]`` of a frame in m/s and rad/s, shape (6,)."""
        fid = self.robot.frame_id(frame)
        pin.forwardKinematics(self.model, self.data, np.asarray(q, float), np.asarray(v, float))
        vel = pin.getFrameVelocity(self.model, self.data, fid, reference_frame(reference))
        return vel.vector.copy()

    def frame_acceleration(self, q: np.ndarray, v: np.ndarray, a: np.ndarray,
                           frame: str | int | None = None,
                           reference: str | pin.ReferenceFrame = "local_world_aligned",
                           classical: bool = True) -> np.ndarray:
        """Acceleration of a frame, shape (6,): ``[linear m/s^2; angular rad/s^2]``.

        Args:
            classical: The classical acceleration of the frame origin (what an accelerometer
                without gravity reads); ``False`` gives Pinocchio's spatial acceleration.
        """
        fid = self.robot.frame_id(frame)
        pin.forwardKinematics(self.model, self.data, np.asarray(q, float), np.asarray(v, float),
                              np.asarray(a, float))
        ref = reference_frame(reference)
        if classical:
            acc = pin.getFrameClassicalAcceleration(self.model, self.data, fid, ref)
        else:
            acc = pin.getFrameAcceleration(self.model, self.data, fid, ref)
        return acc.vector.copy()

    # ---------------------------------------------------------------- batched
    def _pool(self, gravity: bool) -> pin.ModelPool:
        pool = self._pools.get(gravity)
        if pool is None:
            model = self.model.copy()
            if not gravity:
                model.gravity = pin.Motion.Zero()
            pool = pin.ModelPool(model, _THREADS)
            self._pools[gravity] = pool
        return pool

    def invalidate(self) -> None:
        """Forget cached pools after the model's parameters were changed in place."""
        self._pools.clear()
        self.data = self.model.createData()

    def rnea_batch(self, Q: np.ndarray, V: np.ndarray, A: np.ndarray, *,
                   gravity: bool = True) -> np.ndarray:
        """``M(q) a + C(q, v) v (+ g(q))`` for a whole series, in C++ threads; shape (N, nv)."""
        Q = np.asfortranarray(np.asarray(Q, float).T)
        V = np.asfortranarray(np.asarray(V, float).T)
        A = np.asfortranarray(np.asarray(A, float).T)
        out = np.empty((self.model.nv, Q.shape[1]), order="F")
        pin.rneaInParallel(_THREADS, self._pool(gravity), Q, V, A, out)
        return out.T.copy()

    def gravity_batch(self, Q: np.ndarray) -> np.ndarray:
        """``g(q)`` for a series, shape (N, nv)."""
        Z = np.zeros((len(Q), self.model.nv))
        return self.rnea_batch(Q, Z, Z)

    def momentum_batch(self, Q: np.ndarray, V: np.ndarray) -> np.ndarray:
        """Generalized momentum ``p = M(q) v`` in kg m^2/s for a series, shape (N, nv)."""
        return self.rnea_batch(Q, np.zeros_like(V, dtype=float), V, gravity=False)

    def coriolis_transpose_v_batch(self, Q: np.ndarray, V: np.ndarray) -> np.ndarray:
        """``C(q, v)^T v`` for a series, shape (N, nv)."""
        Q = np.asarray(Q, float)
        V = np.asarray(V, float)
        n = len(Q)
        C = np.empty((n, self.model.nv, self.model.nv))
        model, data = self.model, self.data
        for i in range(n):
            C[i] = pin.computeCoriolisMatrix(model, data, Q[i], V[i])
        return np.einsum("nij,ni->nj", C, V)

    def mass_matrix_batch(self, Q: np.ndarray) -> np.ndarray:
        """``M(q)`` for a series, shape (N, nv, nv)."""
        Q = np.asarray(Q, float)
        out = np.empty((len(Q), self.model.nv, self.model.nv))
        for i in range(len(Q)):
            M = pin.crba(self.model, self.data, Q[i])
            out[i] = np.triu(M) + np.triu(M, 1).T
        return out

    def frame_jacobian_batch(self, Q: np.ndarray, frame: str | int | None = None,
                             reference: str | pin.ReferenceFrame = "local_world_aligned"
                             ) -> np.ndarray:
        """Frame Jacobians for a series, shape (N, 6, nv)."""
        fid = self.robot.frame_id(frame)
        ref = reference_frame(reference)
        Q = np.asarray(Q, float)
        out = np.empty((len(Q), 6, self.model.nv))
        model, data = self.model, self.data
        for i in range(len(Q)):
            out[i] = pin.computeFrameJacobian(model, data, Q[i], fid, ref)
        return out

    def frame_placement_batch(self, Q: np.ndarray, frame: str | int | None = None
                              ) -> tuple[np.ndarray, np.ndarray]:
        """World position (N, 3) in m and rotation (N, 3, 3) of a frame over a series."""
        fid = self.robot.frame_id(frame)
        Q = np.asarray(Q, float)
        pos = np.empty((len(Q), 3))
        rot = np.empty((len(Q), 3, 3))
        model, data = self.model, self.data
        for i in range(len(Q)):
            pin.forwardKinematics(model, data, Q[i])
            M = pin.updateFramePlacement(model, data, fid)
            pos[i] = M.translation
            rot[i] = M.rotation
        return pos, rot

    def frame_velocity_batch(self, Q: np.ndarray, V: np.ndarray, frame: str | int | None = None,
                             reference: str | pin.ReferenceFrame = "local_world_aligned"
                             ) -> np.ndarray:
        """Spatial velocities ``[v; omega]`` of a frame over a series, shape (N, 6)."""
        fid = self.robot.frame_id(frame)
        ref = reference_frame(reference)
        Q = np.asarray(Q, float)
        V = np.asarray(V, float)
        out = np.empty((len(Q), 6))
        model, data = self.model, self.data
        for i in range(len(Q)):
            pin.forwardKinematics(model, data, Q[i], V[i])
            out[i] = pin.getFrameVelocity(model, data, fid, ref).vector
        return out

    def frame_acceleration_batch(self, Q: np.ndarray, V: np.ndarray, A: np.ndarray,
                                 frame: str | int | None = None,
                                 reference: str | pin.ReferenceFrame = "local_world_aligned",
                                 classical: bool = True) -> np.ndarray:
        """Frame accelerations over a series, shape (N, 6) (see :meth:`frame_acceleration`)."""
        fid = self.robot.frame_id(frame)
        ref = reference_frame(reference)
        get = pin.getFrameClassicalAcceleration if classical else pin.getFrameAcceleration
        out = np.empty((len(Q), 6))
        model, data = self.model, self.data
        for i in range(len(Q)):
            pin.forwardKinematics(model, data, np.asarray(Q[i], float), np.asarray(V[i], float),
                                  np.asarray(A[i], float))
            out[i] = get(model, data, fid, ref).vector
        return out

    # ---------------------------------------------------------------- snapshot
    if TYPE_CHECKING:
        from .snapshot import KinematicsSnapshot

    def at(self, q: np.ndarray, *, jacobians: bool = False) -> KinematicsSnapshot:
        """Kinematics at ``q`` computed once: then placements and Jacobians of any frames are
        reads (:class:`~forceobs.snapshot.KinematicsSnapshot`, with its own ``pinocchio.Data``).

        Args:
            q: Configuration, shape (nq,).
            jacobians: Compute the joint Jacobians in the same pass (else on the first read).
        """
        from .snapshot import KinematicsSnapshot

        return KinematicsSnapshot(self.robot, q, jacobians=jacobians)
