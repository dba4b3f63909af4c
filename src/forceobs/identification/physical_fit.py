"""Physically consistent inertial identification: every link a real body, by construction.

Log-Cholesky pseudo-inertias (Rucker & Wensing 2022), rotor inertias and ``Fc, Fv >= 0``;
CasADi/IPOPT minimises the weighted torque misfit plus a prior pulling toward the URDF with a
spread of :data:`PRIOR_SHARE` (the directions the data do not excite). docs/robots.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from forceobs.friction.law import coulomb_viscous_columns

if TYPE_CHECKING:
    from forceobs.identification.fit import FrictionFit
    from forceobs.identification.friction_id import Prepared
    from forceobs.model.robot import Robot

#: Spread of the pull toward the URDF, as a share of each body's own magnitudes.
PRIOR_SHARE = 0.3
#: Spread of the pull on rotor inertias toward the starting model's, kg m^2.
ARMATURE_PRIOR = 1.0


@dataclass
class PhysicalFit:
    """The result of :func:`fit_physical`.

    Attributes:
        parameters: Full parameter vector (10 per body about the joint frame origins, then
            one rotor inertia per DoF), every body physical.
        friction: ``(nv, 3)`` Fc, Fv, F0 fitted with them.
        residual_rms: RMS fit residual per joint, N m.
        iterations: IPOPT iterations; status: its return status.
    """

    parameters: np.ndarray
    friction: np.ndarray
    residual_rms: np.ndarray
    iterations: int
    status: str


def pseudo_from_params(p):
    """4x4 pseudo-inertia of Pinocchio-ordered ``[m, h, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]``."""
    m, h = p[0], p[1:4]
    inertia = np.array([[p[4], p[5], p[7]], [p[5], p[6], p[8]], [p[7], p[8], p[9]]])
    J = np.zeros((4, 4))
    J[:3, :3] = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    J[:3, 3] = J[3, :3] = h
    J[3, 3] = m
    return J


def log_cholesky_of(J: np.ndarray, floor: float = 1e-8) -> np.ndarray:
    """The 10 log-Cholesky numbers of a pseudo-inertia (eigenvalues floored to ``floor`` of the
    largest when it is not positive definite): ``log diag(U)`` then the upper off-diagonals
    row by row."""
    lam, vec = np.linalg.eigh(0.5 * (J + J.T))
    lam = np.maximum(lam, floor * max(float(lam.max()), 1e-12))
    J = (vec * lam) @ vec.T
    L = np.linalg.cholesky(J[::-1, ::-1])
    U = L[::-1, ::-1]                             # upper triangular, U U^T = J
    iu = np.triu_indices(4, 1)
    return np.concatenate([np.log(np.diag(U)), U[iu]])


def _params_expr(cs, theta):
    """CasADi: Pinocchio-ordered parameters of the log-Cholesky numbers ``theta`` (10)."""
    U = cs.SX.zeros(4, 4)
    for k in range(4):
        U[k, k] = cs.exp(theta[k])
    iu = np.triu_indices(4, 1)
    for k, (r, c) in enumerate(zip(*iu, strict=True)):
        U[int(r), int(c)] = theta[4 + k]
    J = U @ U.T
    S = J[:3, :3]
    tr = S[0, 0] + S[1, 1] + S[2, 2]
    # I = tr(S) 1 - S
    return cs.vertcat(J[3, 3], J[0, 3], J[1, 3], J[2, 3], tr - S[0, 0], -S[0, 1], tr - S[1, 1],
                      -S[0, 2], -S[1, 2], tr - S[2, 2])


def prior_spread(p0: np.ndarray, share: float = PRIOR_SHARE) -> np.ndarray:
    """Spread of each of a body's 10 parameters in the pull toward ``p0``."""
    m = abs(float(p0[0]))
    h = float(np.linalg.norm(p0[1:4]))
    inertia = np.array([[p0[4], p0[5], p0[7]], [p0[5], p0[6], p0[8]], [p0[7], p0[8], p0[9]]])
    big = float(np.abs(np.linalg.eigvalsh(inertia)).max())
    s = np.empty(10)
    s[0] = share * m + 1e-2
    s[1:4] = share * h + share * 0.05 * m + 1e-3
    s[4:] = share * big + 1e-4
    return s


def fit_physical(robot: Robot, prep: Prepared, fit: FrictionFit, sel: np.ndarray | None = None,
                 *, share: float = PRIOR_SHARE, max_iter: int = 500) -> PhysicalFit:
    """Link parameters (every body physical), rotor inertias >= 0 and Coulomb-viscous friction
    (``Fc, Fv >= 0``) from the prepared log (module docstring).

    Args:
        robot: The starting model (its URDF values are the pull's centre).
        prep: The prepared identification log (:func:`.friction_id.prepare`).
        fit: The unconstrained joint fit of the same log: its residual level per joint weights
            the rows, its friction shape (sign smoothing, offset) is kept, its values start.
        sel: Samples of ``prep`` to use (default: about 2000).
    """
    import casadi as cs

    from forceobs.identification.regressor import inertial_parameters, regressor_batch

    nv = robot.nv
    nb = robot.model.njoints - 1
    if sel is None:
        sel = np.arange(0, len(prep.t), max(1, len(prep.t) // 2000))
    q, v, a, tau, mask = prep.q[sel], prep.v[sel], prep.a[sel], prep.tau[sel], prep.mask[sel]
    Y = regressor_batch(robot, q, v, a)                       # (n, nv, P)
    P = Y.shape[2]
    vs = float(getattr(fit.model, "velocity_scale", 0.0) or 0.0)
    offset = "F0" in fit.params
    F = coulomb_viscous_columns(v, vs)                        # (n, nv, 3 nv): s, qd, 1
    if not offset:
        F[:, :, 2::3] = 0.0
    A = np.concatenate([Y, F], axis=2)
    sigma = np.maximum(np.asarray(fit.residual_rms, float), 1e-9)
    w = np.where(mask, 1.0 / sigma, 0.0)                      # unused rows weigh nothing
    Aw = (A * w[:, :, None]).reshape(-1, A.shape[2])
    bw = (tau * w).reshape(-1)
    H = Aw.T @ Aw
    g = Aw.T @ bw
    c = float(bw @ bw)
    rows = max(int(mask.sum()), 1)

    pi0 = inertial_parameters(robot)
    theta = cs.SX.sym("theta", 10 * nb)
    arm = cs.SX.sym("arm", nv)
    phi = cs.SX.sym("phi", 3 * nv)
    pis = [_params_expr(cs, theta[10 * i:10 * i + 10]) for i in range(nb)]
    x = cs.vertcat(*pis, arm, phi)
    quad = (cs.dot(x, cs.mtimes(cs.DM(H), x)) - 2 * cs.dot(cs.DM(g), x) + c)
    prior = cs.SX(0)
    for i in range(nb):
        sp = prior_spread(pi0[10 * i:10 * i + 10], share)
        prior += cs.sumsqr((pis[i] - cs.DM(pi0[10 * i:10 * i + 10])) / cs.DM(sp))
    prior += cs.sumsqr((arm - cs.DM(pi0[10 * nb:])) / ARMATURE_PRIOR)
    f = (quad + prior) / rows
    z = cs.vertcat(theta, arm, phi)
    theta0 = np.concatenate([log_cholesky_of(pseudo_from_params(pi0[10 * i:10 * i + 10]))
                             for i in range(nb)])
    start = np.stack([np.maximum(fit.params["Fc"], 0), np.maximum(fit.params["Fv"], 0),
                      fit.params["F0"] if offset else np.zeros(nv)], axis=1).reshape(-1)
    z0 = np.concatenate([theta0, np.maximum(pi0[10 * nb:], 0.0), start])
    lb = np.full(z0.size, -np.inf)
    ub = np.full(z0.size, np.inf)
    lb[10 * nb:10 * nb + nv] = 0.0
    for j in range(nv):
        lb[10 * nb + nv + 3 * j:10 * nb + nv + 3 * j + 2] = 0.0
        if not offset:
            lb[10 * nb + nv + 3 * j + 2] = ub[10 * nb + nv + 3 * j + 2] = 0.0
    solver = cs.nlpsol("physical", "ipopt", {"x": z, "f": f},
                       {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False,
                        "ipopt.max_iter": max_iter, "ipopt.tol": 1e-9})
    sol = solver(x0=z0, lbx=lb, ubx=ub)
    stats = solver.stats()
    xs = np.asarray(cs.Function("x", [z], [x])(sol["x"])).ravel()
    xs[10 * nb:P] = np.maximum(xs[10 * nb:P], 0.0)     # IPOPT's bounds hold to round-off
    e = np.where(mask, tau - A @ xs, 0.0)
    rms = np.array([np.sqrt(np.mean(e[mask[:, j], j] ** 2)) if mask[:, j].any() else np.nan
                    for j in range(nv)])
    fr = xs[P:].reshape(nv, 3)
    fr[:, :2] = np.maximum(fr[:, :2], 0.0)
    return PhysicalFit(xs[:P], fr, rms, int(stats.get("iter_count", -1)),
                       str(stats.get("return_status", "")))
