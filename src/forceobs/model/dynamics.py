"""Rigid-body dynamics and frame kinematics of a :class:`~forceobs.Robot`, per sample and batched:
``M(q) qdd + C(q, qd) qd + g(q) = tau + tau_ext - tau_f(qd)`` in SI units (docs/design.md).
Batched calls take ``Q (N, nq)``, ``V (N, nv)`` and run the RNEA terms in C++ threads
(``C^T v`` from two RNEA passes, no Coriolis matrix: docs/observer.md); their model copies are
checked against the model's fingerprint on every call, so in-place edits reach them.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from forceobs.model.chain import chain_jacobian, chain_of, chain_placement
from forceobs.model.spatial import reference_frame

if TYPE_CHECKING:
    from forceobs.model.robot import Robot

_THREADS = max(1, min(2, os.cpu_count() or 1))
# displacement |e v|_inf of the central difference for (dM/dt) v, and e <= 3e-6 s: truncation
# ~ (3e-6)^2 / 6 and rounding ~ 1e-16 / 3e-6 of |M| |v|^2, and the displaced gravity's share
# e^2 |dg/dq v| in p: all far below any model or sensor error (tests/test_dynamics.py)
_FD_STEP = 3e-6
# series at least this long take the numpy chain kinematics (model/chain.py): its fixed cost of
# ~170 us (a few hundred small numpy calls) beats Pinocchio's ~1.3 us a sample from ~200 samples
_VECTOR_MIN = 256


def model_fingerprint(model: pin.Model) -> np.ndarray:
    """The dynamic parameters of a model as one vector (what the batched RNEA terms depend on)."""
    parts = [np.asarray(model.gravity.vector, float), np.asarray(model.armature, float),
             np.asarray(model.rotorInertia, float), np.asarray(model.rotorGearRatio, float)]
    parts += [I.toDynamicParameters() for I in model.inertias]
    parts += [M.homogeneous[:3].ravel() for M in model.jointPlacements]
    return np.concatenate(parts)


def coriolis_transpose_v(model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray
                         ) -> np.ndarray:
    """``C(q, v)^T v`` in N m at one sample, shape (nv,), from Pinocchio's Coriolis matrix (with
    ``dM/dt = C + C^T``): the one per-sample ``C^T v`` of forceobs (the series:
    :meth:`Dynamics.momentum_terms_batch`, checked against it in tests/test_dynamics.py)."""
    return v.dot(pin.computeCoriolisMatrix(model, data, q, v))


class SampleTerms:
    """The momentum observer's terms at one sample on a model read once (docs/observer.md).

    ``terms(q, v)`` returns new arrays ``p = M(q) v`` in kg m^2/s (an RNEA pass with zero
    gravity and velocity) and ``w = C(q, v)^T v - g(q)`` in N m (:func:`coriolis_transpose_v`),
    both (nv,). Three Pinocchio calls: for one sample cheaper than the batch's two displaced
    RNEA passes and their set-up. The model's parameters are copied at construction (build a
    new one after an in-place change).

    Args:
        model: The Pinocchio model.
    """

    def __init__(self, model: pin.Model) -> None:
        self.model = model.copy()
        self.data = self.model.createData()
        self._nog = model.copy()
        self._nog.gravity = pin.Motion.Zero()
        self._nog_data = self._nog.createData()
        self._zero = np.zeros(model.nv)

    def __call__(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p = pin.rnea(self._nog, self._nog_data, q, self._zero, v)
        w = coriolis_transpose_v(self.model, self.data, q, v)
        w -= pin.computeGeneralizedGravity(self.model, self.data, q)
        return p, w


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
        self._fingerprint: np.ndarray | None = None
        # q (+) e v is q + e v when every joint's configuration space is a vector space
        q0 = pin.neutral(self.model)
        dv = np.linspace(0.1, 0.7, self.model.nv)
        self._euclidean = (self.model.nq == self.model.nv
                           and np.allclose(pin.integrate(self.model, q0, dv), q0 + dv,
                                           rtol=0.0, atol=1e-14))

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
        return coriolis_transpose_v(self.model, self.data, np.asarray(q, float),
                                    np.asarray(v, float))

    def momentum_terms(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``p = M(q) v`` (kg m^2/s) and ``w = C(q, v)^T v - g(q)`` (N m) at one sample, (nv,)
        each (:class:`SampleTerms`; the series: :meth:`momentum_terms_batch`)."""
        return SampleTerms(self.model)(np.asarray(q, float), np.asarray(v, float))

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
                                        reference_frame(reference)).reshape(6, -1).copy()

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
        fp = model_fingerprint(self.model)
        if self._fingerprint is None or fp.shape != self._fingerprint.shape \
                or not np.array_equal(fp, self._fingerprint):
            self._pools.clear()            # the model changed in place since the pools were made
            self._fingerprint = fp
        pool = self._pools.get(gravity)
        if pool is None:
            model = self.model.copy()
            if not gravity:
                model.gravity = pin.Motion.Zero()
            pool = pin.ModelPool(model, _THREADS)
            self._pools[gravity] = pool
        return pool

    def invalidate(self) -> None:
        """Forget cached pools and data (not needed after an in-place parameter change: the
        batched calls notice it; kept for a change of the model's structure)."""
        self._pools.clear()
        self._fingerprint = None
        self.data = self.model.createData()

    def rnea_batch(self, Q: np.ndarray, V: np.ndarray, A: np.ndarray, *,
                   gravity: bool = True) -> np.ndarray:
        """``M(q) a + C(q, v) v (+ g(q))`` for a whole series, in C++ threads; shape (N, nv)."""
        Q = np.asfortranarray(np.asarray(Q, float).T)
        V = np.asfortranarray(np.asarray(V, float).T)
        A = np.asfortranarray(np.asarray(A, float).T)
        out = np.empty((self.model.nv, Q.shape[1]), order="F")
        pin.rneaInParallel(_THREADS, self._pool(gravity), Q, V, A, out)
        return out.T                    # (nv, N) in Fortran order is (N, nv) in C order: no copy

    def gravity_batch(self, Q: np.ndarray) -> np.ndarray:
        """``g(q)`` for a series, shape (N, nv)."""
        Z = np.zeros((len(Q), self.model.nv))
        return self.rnea_batch(Q, Z, Z)

    def momentum_batch(self, Q: np.ndarray, V: np.ndarray) -> np.ndarray:
        """Generalized momentum ``p = M(q) v`` in kg m^2/s for a series, shape (N, nv)."""
        return self.rnea_batch(Q, np.zeros_like(V, dtype=float), V, gravity=False)

    def _displaced(self, Q: np.ndarray, V: np.ndarray, e: np.ndarray) -> np.ndarray:
        """``q (+) e v`` per sample, shape (N, nq)."""
        if self._euclidean:
            return Q + e[:, None] * V
        out = np.empty_like(Q)
        for i in range(len(Q)):
            out[i] = pin.integrate(self.model, Q[i], e[i] * V[i])
        return out

    def momentum_terms_batch(self, Q: np.ndarray, V: np.ndarray
                             ) -> tuple[np.ndarray, np.ndarray]:
        """``p = M(q) v`` and ``w = C(q, v)^T v - g(q)`` for a series, both (N, nv).

        Two RNEA passes a sample, in C++ threads, no Coriolis matrix (module docstring): at
        ``q - e v`` with velocity ``v`` and acceleration ``v / e``, and at ``q + e v`` with
        ``-v / e``,

            f- = M(q - e v) v / e + C(q - e v, v) v + g(q - e v)
            f+ = -M(q + e v) v / e + C(q + e v, v) v + g(q + e v)

        so ``-(f- + f+) / 2 = (dM/dt) v - C v - g = C^T v - g`` and
        ``e (f- - f+) / 2 = M(q) v``, both with an error ``O(e^2)`` of the derivatives along
        ``v`` (``e = 3e-6 s / max(|v|_inf, 1 rad/s)``: ~1e-10 relative).
        """
        Q = np.asarray(Q, float)
        V = np.asarray(V, float)
        n = len(Q)
        vmax = np.abs(V).max(axis=1) if n else np.zeros(0)
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            # a non-finite log gives non-finite terms, which the callers report as one error
            e = _FD_STEP / np.maximum(vmax, 1.0)      # e |v|_inf <= 3e-6 and e <= 3e-6 s
            QQ = np.empty((2 * n, Q.shape[1]))
            QQ[:n] = self._displaced(Q, V, -e)
            QQ[n:] = self._displaced(Q, V, e)
            AA = np.empty((2 * n, V.shape[1]))
            np.divide(V, e[:, None], out=AA[:n])
            np.negative(AA[:n], out=AA[n:])
        f = self.rnea_batch(QQ, np.concatenate([V, V]), AA)
        with np.errstate(over="ignore", invalid="ignore"):
            p = (0.5 * e)[:, None] * (f[:n] - f[n:])
            w = -0.5 * (f[:n] + f[n:])
        return p, w

    def coriolis_transpose_v_batch(self, Q: np.ndarray, V: np.ndarray) -> np.ndarray:
        """``C(q, v)^T v`` for a series, shape (N, nv), O(n) a sample (module docstring)."""
        _, w = self.momentum_terms_batch(Q, V)
        return w + self.gravity_batch(Q)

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
        """Frame Jacobians for a series, shape (N, 6, nv).

        Vectorized over the samples when the frame's chain is of 1-DoF joints and the series
        has at least 256 samples (:mod:`forceobs.model.chain`), else a Pinocchio call a
        sample."""
        fid = self.robot.frame_id(frame)
        ref = reference_frame(reference)
        Q = np.asarray(Q, float)
        model, data = self.model, self.data
        f = model.frames[fid]
        chain = chain_of(model, f.parentJoint) if len(Q) >= _VECTOR_MIN else None
        if chain is not None:
            return chain_jacobian(chain, Q, f.placement, model.nv, ref)
        out = np.empty((len(Q), 6, model.nv))
        for i in range(len(Q)):
            # reshape: for a single joint eigenpy hands the 6x1 matrix over as a (6,) vector
            out[i] = pin.computeFrameJacobian(model, data, Q[i], fid, ref).reshape(6, -1)
        return out

    def frame_placement_batch(self, Q: np.ndarray, frame: str | int | None = None
                              ) -> tuple[np.ndarray, np.ndarray]:
        """World position (N, 3) in m and rotation (N, 3, 3) of a frame over a series."""
        fid = self.robot.frame_id(frame)
        Q = np.asarray(Q, float)
        model, data = self.model, self.data
        f = model.frames[fid]
        chain = chain_of(model, f.parentJoint) if len(Q) >= _VECTOR_MIN else None
        if chain is not None:
            return chain_placement(chain, Q, f.placement)
        pos = np.empty((len(Q), 3))
        rot = np.empty((len(Q), 3, 3))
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
        from forceobs.model.snapshot import KinematicsSnapshot

    def at(self, q: np.ndarray, *, jacobians: bool = False) -> KinematicsSnapshot:
        """Kinematics at ``q`` computed once: then placements and Jacobians of any frames are
        reads (:class:`~forceobs.model.snapshot.KinematicsSnapshot`, with its own
        ``pinocchio.Data``).

        Args:
            q: Configuration, shape (nq,).
            jacobians: Compute the joint Jacobians in the same pass (else on the first read).
        """
        from forceobs.model.snapshot import KinematicsSnapshot

        return KinematicsSnapshot(self.robot, q, jacobians=jacobians)
