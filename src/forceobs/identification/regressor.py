"""Rigid-body joint torque regressor and its base (identifiable) parameters.

``M qdd + C qd + g = Y pi`` (Pinocchio's ``computeJointTorqueRegressor``), ``pi`` 10 per body
``[m, m c_x, m c_y, m c_z, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]`` about the joint frame origin, plus one
rotor-inertia column per DoF (``armature * qdd``). The base columns: a column-pivoted QR.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from scipy.linalg import qr

from forceobs.model.joints import limited_coordinates

if TYPE_CHECKING:
    from forceobs.model.robot import Robot

PARAM_NAMES = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")


def n_parameters(robot: Robot) -> int:
    """Columns of :func:`regressor_batch`: 10 per body plus one armature per DoF."""
    return 10 * (robot.model.njoints - 1) + robot.nv


def regressor_batch(robot: Robot, Q: np.ndarray, V: np.ndarray, A: np.ndarray) -> np.ndarray:
    """Joint torque regressor over a series, shape (N, nv, n_parameters).

    ``regressor_batch(...) @ inertial_parameters(robot)`` equals RNEA ``M qdd + C qd + g``.
    """
    model = robot.model
    data = model.createData()
    Q, V, A = (np.asarray(x, float) for x in (Q, V, A))
    nb = 10 * (model.njoints - 1)
    out = np.zeros((len(Q), model.nv, nb + model.nv))
    diag = np.arange(model.nv)
    for i in range(len(Q)):
        out[i, :, :nb] = pin.computeJointTorqueRegressor(model, data, Q[i], V[i], A[i])
    out[:, diag, nb + diag] = A
    return out


def parameter_names(robot: Robot) -> list[str]:
    """Names ``<joint>.<param>`` of the regressor columns (the body moved by each joint)."""
    return [f"{j}.{p}" for j in robot.joint_names for p in PARAM_NAMES] + \
        [f"{d}.armature" for d in robot.dof_names]


def inertial_parameters(robot: Robot) -> np.ndarray:
    """The model's parameter vector ``pi`` (10 per body, then armatures).

    Ordered as the columns of :func:`regressor_batch`.
    """
    return np.concatenate([robot.model.inertias[j].toDynamicParameters()
                           for j in range(1, robot.model.njoints)] + [robot.model.armature])


@dataclass(frozen=True)
class BaseColumns:
    """Independent regressor columns of a data set.

    Attributes:
        index: Indices of the base columns into the full regressor, sorted.
        rank: Number of base columns.
        n_params: Number of columns of the full regressor.
        names: Parameter names of the base columns.
    """

    index: np.ndarray
    rank: int
    n_params: int
    names: list[str]


def base_columns(robot: Robot, Y: np.ndarray, rtol: float = 1e-8) -> BaseColumns:
    """Base columns of a stacked regressor ``Y`` (rows, n_params) by column-pivoted QR."""
    scale = np.linalg.norm(Y, axis=0)
    keep = scale > rtol * max(scale.max(), 1e-300)
    idx_nz = np.flatnonzero(keep)
    Yn = Y[:, idx_nz] / scale[idx_nz]
    _, R, piv = qr(Yn, mode="economic", pivoting=True)
    d = np.abs(np.diag(R))
    rank = int((d > rtol ** 0.5 * d[0]).sum()) if d.size else 0
    index = np.sort(idx_nz[piv[:rank]])
    names = parameter_names(robot)
    return BaseColumns(index, rank, Y.shape[1], [names[i] for i in index])


def structural_base_columns(robot: Robot, n: int = 200, seed: int = 0) -> BaseColumns:
    """Base columns for generic motion: random ``q, qd, qdd`` within the joint limits."""
    rng = np.random.default_rng(seed)
    lo, hi = robot.lower_limits, robot.upper_limits
    finite = limited_coordinates(robot.model)
    lo = np.where(finite, lo, -np.pi)
    hi = np.where(finite, hi, np.pi)
    Q = rng.uniform(lo, hi, (n, robot.nq))
    V = rng.uniform(-1, 1, (n, robot.nv))
    A = rng.uniform(-1, 1, (n, robot.nv))
    Y = regressor_batch(robot, Q, V, A).reshape(-1, n_parameters(robot))
    return base_columns(robot, Y)


def condition_number(A: np.ndarray) -> float:
    """2-norm condition number of ``A`` with unit-norm columns (scale-free); inf if deficient."""
    norms = np.linalg.norm(A, axis=0)
    if (norms == 0).any():
        return float("inf")
    An = A / norms
    if An.shape[0] > 4 * An.shape[1]:
        # tall: eigenvalues of the small Gram matrix (exact enough below cond ~ 1e7, and far
        # cheaper than the SVD of the tall matrix)
        lam = np.linalg.eigvalsh(An.T @ An)
        return float(np.sqrt(lam[-1] / lam[0])) if lam[0] > 1e-14 * lam[-1] else float("inf")
    s = np.linalg.svd(An, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else float("inf")
