"""Frame placements and Jacobians over a whole series, vectorized over the samples.

For 1-DoF revolute/continuous/prismatic chains, ``oMj = oMparent * jointPlacement_j *
exp(axis_j q_j)`` and columns ``[z_j x (p_f - p_j); z_j]`` (revolute) or ``[z_j; 0]``
(prismatic), world-aligned, in numpy over all samples (a Pinocchio call a sample costs ~1.4 us).
:func:`chain_of` returns ``None`` for any other joint: the callers then loop with Pinocchio.
Equal to Pinocchio's to rounding (``tests/test_dynamics.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from forceobs.model.spatial import cross, skew

_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


@dataclass(frozen=True)
class ChainJoint:
    kind: str                  # "revolute", "continuous" (q = cos, sin) or "prismatic"
    iq: int                    # first index into q
    iv: int                    # column of the Jacobian
    axis: np.ndarray           # (3,) unit axis in the joint frame
    rot: np.ndarray            # (3, 3) joint placement in its parent
    trans: np.ndarray          # (3,)
    plane: tuple[int, int] | None = None   # (a, b): exp(axis q) turns column a towards b


def _joint(jm: pin.JointModel, placement: pin.SE3) -> ChainJoint | None:
    name = jm.shortname()
    kind: str | None = None
    axis = np.zeros(3)
    for prefix, k in (("JointModelRUB", "continuous"), ("JointModelR", "revolute"),
                      ("JointModelP", "prismatic")):
        tail = name[len(prefix):]
        if name.startswith(prefix) and tail in _AXES:
            kind, axis = k, np.array(_AXES[tail])
            break
    if kind is None:
        unaligned = {"JointModelRevoluteUnaligned": "revolute",
                     "JointModelRevoluteUnboundedUnaligned": "continuous",
                     "JointModelPrismaticUnaligned": "prismatic"}
        if name not in unaligned:
            return None
        kind = unaligned[name]
        # the axis from the joint's motion subspace S = [linear; angular] (the bindings do not
        # expose every joint type's axis)
        jd = jm.createData()
        jm.calc(jd, np.array([1.0, 0.0]) if jm.nq == 2 else np.zeros(1))
        S = np.asarray(jd.S, float).reshape(6)
        axis = S[:3] if kind == "prismatic" else S[3:]
        axis = axis / np.linalg.norm(axis)
    planes: dict[tuple[float, ...], tuple[int, int]] = {
        (1.0, 0.0, 0.0): (1, 2), (0.0, 1.0, 0.0): (2, 0), (0.0, 0.0, 1.0): (0, 1)}
    plane = planes.get(tuple(float(x) for x in axis))
    return ChainJoint(kind, jm.idx_q, jm.idx_v, axis, np.array(placement.rotation),
                      np.array(placement.translation), plane)


def chain_of(model: pin.Model, joint_id: int) -> list[ChainJoint] | None:
    """The joints from the base to ``joint_id``, or None if one of them is not 1-DoF."""
    ids = [int(j) for j in model.supports[joint_id] if j != 0]
    chain = []
    for j in ids:
        joint = _joint(model.joints[j], model.jointPlacements[j])
        if joint is None:
            return None
        chain.append(joint)
    return chain


def chain_kinematics(chain: list[ChainJoint], Q: np.ndarray, frame: pin.SE3
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """World rotation (3, 3, N) and position (3, N) of the frame, and every chain joint's world
    axis (k, 3, N) and origin (k, 3, N), for configurations ``Q (N, nq)``.

    The samples are the last, contiguous axis: each step is a few BLAS products ``(3, 3) @ (3, N)``
    and elementwise operations on whole rows (a batched ``(N, 3, 3) @ (3, 3)`` is 6x slower).
    """
    n = len(Q)
    QT = np.ascontiguousarray(Q.T)
    cos, sin = np.cos(QT), np.sin(QT)
    R = np.broadcast_to(np.eye(3)[:, :, None], (3, 3, n))
    t = np.zeros((3, n))
    axes = np.empty((len(chain), 3, n))
    origins = np.empty((len(chain), 3, n))
    for k, j in enumerate(chain):
        # A = R_parent R_placement, origin = t_parent + R_parent t_placement; with the samples
        # last, row i of a product R B is B^T @ R[i], a (3, 3) @ (3, N) BLAS product
        if k == 0:
            A = np.broadcast_to(j.rot[:, :, None], (3, 3, n))
            t = np.broadcast_to(j.trans[:, None], (3, n)).copy()
        else:
            t = t + np.matmul(j.trans, R)
            A = np.matmul(j.rot.T, R)
        axes[k] = np.matmul(j.axis, A)
        if j.kind == "prismatic":
            t = t + QT[j.iq] * axes[k]
            R = A
        else:
            if j.kind == "revolute":
                c, s = cos[j.iq], sin[j.iq]
            else:
                c, s = QT[j.iq], QT[j.iq + 1]
            if j.plane is not None:
                # about a frame axis: two columns turn, c A_a + s A_b and c A_b - s A_a
                a, b = j.plane
                R = np.array(A)
                R[:, a] = c * A[:, a] + s * A[:, b]
                R[:, b] = c * A[:, b] - s * A[:, a]
            else:
                K = skew(j.axis)
                # Rodrigues: exp(K q) = I + s K + (1 - c) K^2
                AK = np.matmul(np.vstack([K.T, (K @ K).T]), A)
                R = A + s * AK[:, :3] + (1.0 - c) * AK[:, 3:]
        origins[k] = t
    pos = t + np.matmul(np.asarray(frame.translation), R)
    rot = np.matmul(np.asarray(frame.rotation).T, R)
    return rot, pos, axes, origins


# samples per block: the (k, 3, block) work arrays stay in the cache (a whole 65536-sample chunk
# at once is 3x slower, most of it the final transpose)
_BLOCK = 2048


def chain_placement(chain: list[ChainJoint], Q: np.ndarray, frame: pin.SE3
                    ) -> tuple[np.ndarray, np.ndarray]:
    """World position (N, 3) and rotation (N, 3, 3) of the frame."""
    pos = np.empty((len(Q), 3))
    rot = np.empty((len(Q), 3, 3))
    for i in range(0, len(Q), _BLOCK):
        r, p, _, _ = chain_kinematics(chain, Q[i:i + _BLOCK], frame)
        pos[i:i + _BLOCK] = p.T
        rot[i:i + _BLOCK] = r.transpose(2, 0, 1)
    return pos, rot


def chain_jacobian(chain: list[ChainJoint], Q: np.ndarray, frame: pin.SE3, nv: int,
                   reference: pin.ReferenceFrame) -> np.ndarray:
    """Frame Jacobians (N, 6, nv) ``[linear; angular]`` in Pinocchio's convention."""
    J = np.zeros((len(Q), 6, nv))
    if not chain:                               # a frame fixed to the base
        return J
    cols = [j.iv for j in chain]
    prismatic = [k for k, j in enumerate(chain) if j.kind == "prismatic"]
    # columns in order and adjacent (every serial arm): a slice, not a fancy index
    span = slice(cols[0], cols[-1] + 1) if cols == list(range(cols[0], cols[0] + len(cols))) \
        else cols
    for i in range(0, len(Q), _BLOCK):
        rot, pos, axes, origins = chain_kinematics(chain, Q[i:i + _BLOCK], frame)
        if reference == pin.ReferenceFrame.WORLD:
            lever = -origins                   # the point at the world origin
        else:
            lever = pos[None] - origins
        lin = cross(axes, lever, axis=1)
        ang = axes
        if prismatic:
            lin[prismatic] = axes[prismatic]
            ang = axes.copy()
            ang[prismatic] = 0.0
        if reference == pin.ReferenceFrame.LOCAL:
            # R^T x: component i is column i of R dotted with x
            lin = np.einsum("jin,kjn->kin", rot, lin)
            ang = np.einsum("jin,kjn->kin", rot, ang)
        block = J[i:i + _BLOCK]
        block[:, :3, span] = lin.transpose(2, 1, 0)
        block[:, 3:, span] = ang.transpose(2, 1, 0)
    return J
