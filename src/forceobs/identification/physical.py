"""Identified inertial parameters made physical before they are written (docs/robots.md).

A link is a body that can exist when its pseudo-inertia ``J = [[tr(I)/2 1 - I, h], [h^T, m]]``
is positive semi-definite (Wensing, Kim & Slotine 2017). :func:`project_link` takes the nearest
(Frobenius on ``J``) with eigenvalues above a floor; :func:`physical_description` first moves
the links along the regressor's null space (alternating projections).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from forceobs.model.description import (
    LinkInertia,
    RobotDescription,
    sym,
    transform_parameters,
    unsym,
)

if TYPE_CHECKING:
    from forceobs.model.robot import Robot

#: Smallest eigenvalue of a projected pseudo-inertia, relative to its largest.
FLOOR = 1e-6
#: Iterations of the alternating projections.
MAX_ITERATIONS = 5000


def pseudo_inertia(li: LinkInertia) -> np.ndarray:
    """The 4x4 pseudo-inertia ``[[tr(I)/2 1 - I, h], [h^T, m]]`` (I, h about the link origin)."""
    inertia = sym(li.inertia)
    J = np.zeros((4, 4))
    J[:3, :3] = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    J[:3, 3] = J[3, :3] = li.first_moment
    J[3, 3] = li.mass
    return J


def from_pseudo_inertia(J: np.ndarray) -> LinkInertia:
    """Inverse of :func:`pseudo_inertia`: ``I = tr(S) 1 - S`` with ``S`` the upper 3x3 block."""
    S = 0.5 * (J[:3, :3] + J[:3, :3].T)
    return LinkInertia(float(J[3, 3]), 0.5 * (J[:3, 3] + J[3, :3]),
                       unsym(np.trace(S) * np.eye(3) - S))


def project_link(li: LinkInertia, floor: float = FLOOR) -> LinkInertia:
    """The physical link nearest to ``li`` (pseudo-inertia eigenvalues clipped to ``floor``
    times the largest); ``li`` unchanged when it is physical already."""
    if li.is_physical():
        return li
    lam, vec = np.linalg.eigh(pseudo_inertia(li))
    top = max(float(lam.max()), 1e-12)
    lam = np.maximum(lam, floor * top)
    return from_pseudo_inertia((vec * lam) @ vec.T)


def physical_links(links: dict[str, LinkInertia]) -> tuple[dict[str, LinkInertia], list[str]]:
    """Every link projected with :func:`project_link`; also the names of those that changed."""
    out, changed = {}, []
    for name, li in links.items():
        out[name] = project_link(li)
        if out[name] is not li:
            changed.append(name)
    return out, changed


def nonnegative_armature(armature: dict[str, float], tol: float = 1e-9
                         ) -> dict[str, float]:
    """Rotor inertias (kg m^2) with round-off below zero (down to ``-tol``) set to 0.

    The bounded fit keeps them ``>= 0`` up to round-off; anything more negative is a defect
    and raises ``ValueError``.
    """
    out = {}
    for name, a in armature.items():
        if not a >= -tol:
            raise ValueError(f"rotor inertia of {name} is {a} kg m^2 after a bounded fit")
        out[name] = max(float(a), 0.0)
    return out


#: Upper-triangle entries of a symmetric 4x4 in the order of :func:`_jvec` (Frobenius-orthonormal).
_IU = np.triu_indices(4)
_WEIGHT = np.where(_IU[0] == _IU[1], 1.0, np.sqrt(2.0))


def _jvec(J: np.ndarray) -> np.ndarray:
    return J[_IU] * _WEIGHT


def _jmat(z: np.ndarray) -> np.ndarray:
    J = np.zeros((4, 4))
    J[_IU] = z / _WEIGHT
    return J + np.triu(J, 1).T


def _params(li: LinkInertia) -> np.ndarray:
    return li.dynamic_parameters()


def _z_of(p: np.ndarray) -> np.ndarray:
    return _jvec(pseudo_inertia(LinkInertia.from_dynamic_parameters(p)))


def _p_of(z: np.ndarray) -> np.ndarray:
    return from_pseudo_inertia(_jmat(z)).dynamic_parameters()


@dataclass
class PhysicalResult:
    """What :func:`physical_description` did.

    Attributes:
        description: The description with every link physical and rotor inertias >= 0.
        unphysical: Links of ``desc`` that were not physically consistent.
        changed: Links whose values were changed (to make those physical).
        torque_rms: Per DoF, RMS change of the rigid-body torque on the log's samples, N m.
        kept_torques: Whether the links were made physical within the log's null space (the
            torques on the log unchanged up to round-off) rather than by the plain projection.
    """

    description: RobotDescription
    unphysical: list[str]
    changed: list[str]
    torque_rms: np.ndarray
    kept_torques: bool


def physical_description(robot: Robot, desc: RobotDescription, q: np.ndarray, v: np.ndarray,
                         a: np.ndarray) -> PhysicalResult:
    """Make ``desc``'s links physical, changing the rigid-body torque on ``(q, v, a)`` as little
    as the data allow (see the module docstring); rotor inertias within round-off of zero are
    set to zero.

    Args:
        robot: The robot ``desc`` was made from (:func:`~forceobs.model.robot.
            description_from_parameters`): same URDF and locks.
        desc: Its description with identified links (link frames, about their origins).
        q, v, a: Samples of the identification log (N, nq/nv), rad, rad/s, rad/s^2.
    """
    from forceobs.identification.regressor import regressor_batch

    out = replace(desc, armature=nonnegative_armature(desc.armature))
    model = robot.model
    frames = {f.name: f for f in model.frames if f.type == pin.FrameType.BODY}
    names = [n for n in desc.links if n in frames and frames[n].parentJoint > 0]
    unphysical = [n for n in names if not desc.links[n].is_physical()]
    if not unphysical:
        return PhysicalResult(out, [], [], np.zeros(robot.nv), True)
    Y = regressor_batch(robot, q, v, a)                     # (N, nv, P)
    Y = Y.reshape(-1, Y.shape[2])
    # columns of the torque in the links' z coordinates: Y_body T_X (dp/dz)
    cols = []
    for n in names:
        f = frames[n]
        jid = f.parentJoint
        X = f.placement
        D = np.zeros((10, 10))
        for k in range(10):
            e = np.zeros(10)
            e[k] = 1.0
            D[:, k] = transform_parameters(_p_of(e) - _p_of(np.zeros(10)), X.rotation,
                                           X.translation)
        cols.append(Y[:, 10 * (jid - 1):10 * jid] @ D)
    A = np.concatenate(cols, axis=1)
    s, Vt = np.linalg.svd(A, full_matrices=True)[1:]
    rank = int((s > 1e-9 * s[0]).sum()) if s.size and s[0] > 0 else 0
    N = Vt[rank:].T                                          # null space of A, orthonormal
    z0 = np.concatenate([_z_of(_params(desc.links[n])) for n in names])
    floors = []
    for i in range(len(names)):
        lam = np.linalg.eigvalsh(_jmat(z0[10 * i:10 * i + 10]))
        floors.append(FLOOR * max(float(np.abs(lam).max()), 1e-12))

    def clip(z: np.ndarray) -> np.ndarray:
        out_z = z.copy()
        for i in range(len(names)):
            lam, vec = np.linalg.eigh(_jmat(z[10 * i:10 * i + 10]))
            if lam[0] < floors[i]:
                out_z[10 * i:10 * i + 10] = _jvec((vec * np.maximum(lam, floors[i])) @ vec.T)
        return out_z

    def physical(z: np.ndarray) -> bool:
        return all(LinkInertia.from_dynamic_parameters(_p_of(z[10 * i:10 * i + 10]))
                   .is_physical() for i in range(len(names)))

    z, kept = z0, False
    for _ in range(MAX_ITERATIONS if N.shape[1] else 0):
        z_next = z0 + N @ (N.T @ (clip(z) - z0))
        if physical(z_next):
            z, kept = z_next, True
            break
        if np.linalg.norm(z_next - z) <= 1e-13 * (1.0 + np.linalg.norm(z)):
            z = z_next
            break                                # stalled: the two sets do not meet
        z = z_next
    if not kept:
        z = clip(z)
    links = dict(desc.links)
    changed = []
    for i, n in enumerate(names):
        new = LinkInertia.from_dynamic_parameters(_p_of(z[10 * i:10 * i + 10]))
        if not np.allclose(new.dynamic_parameters(), desc.links[n].dynamic_parameters(),
                           rtol=0, atol=1e-12):
            links[n] = new
            changed.append(n)
    dtau = (A @ (z - z0)).reshape(-1, robot.nv)
    return PhysicalResult(replace(out, links=links), unphysical, changed,
                          np.sqrt(np.mean(dtau ** 2, axis=0)), kept)
