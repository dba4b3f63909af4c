"""The point-contact core that the single- and the two-contact searches share (docs/contact.md).

Surface points fixed on their links with outward normals and polyhedral friction cones, kept in
their joint's frame (the links on one joint are one *body*); :meth:`ContactSurface.kinematics`
reads placements and ``LOCAL_WORLD_ALIGNED`` Jacobians at ``q`` once; point Jacobians
``J_p = J_lin - [p - o]x J_ang`` and best pushes come from :mod:`.kernel`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pinocchio as pin

from forceobs.errors import InvalidParameter
from forceobs.model.spatial import cross, tangent_basis
from forceobs.observers.contact.isolate import joint_frame
from forceobs.observers.contact.kernel import point_jacobians, score_points

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from forceobs.model.robot import Robot
    from forceobs.observers.contact.surface import Surface

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class Kinematics(NamedTuple):
    """The used joints at one configuration (index: the joint slot of :class:`ContactSurface`).

    Attributes:
        R: Rotations (J, 3, 3), joint axes to world.
        o: Origins (J, 3) in m, world.
        J_lin: Linear Jacobian rows (J, 3, nv) at the origins, world axes (m/s per rad/s).
        J_ang: Angular Jacobian rows (J, 3, nv), world axes.
    """

    R: np.ndarray
    o: np.ndarray
    J_lin: np.ndarray
    J_ang: np.ndarray


def cone_generators(normals: np.ndarray, mu: float, m: int) -> np.ndarray:
    """Edges of the polyhedral friction cones about the inward normals ``-normals``.

    Args:
        normals: Outward unit normals, shape (P, 3).
        mu: Friction coefficient (the edges lie on the circular cone of half-angle atan(mu)).
        m: Number of edges (>= 3).

    Returns:
        Unit edge directions, shape (P, m, 3), counter-clockwise about ``-n``.
    """
    n = np.asarray(normals, float)
    t1, t2 = tangent_basis(n)
    t2 = -t2                                   # counter-clockwise about -n
    th = 2 * np.pi * np.arange(m) / m
    D = (-n[:, None, :] + mu * (np.cos(th)[None, :, None] * t1[:, None, :]
                                + np.sin(th)[None, :, None] * t2[:, None, :]))
    return D / math.sqrt(1.0 + mu * mu)


def coarse_sample(n: int, k: int, rng: np.random.Generator) -> np.ndarray:
    """``k`` of ``n`` surface indices drawn without replacement, sorted (all when ``n <= k``)."""
    return np.arange(n) if n <= k else np.sort(rng.choice(n, k, replace=False))


class ContactSurface:
    """A sampled :class:`~.surface.Surface` made ready for point contacts on a robot.

    Args:
        surface: The candidate points (in their joints' frames, m).
        mu: Friction coefficient of the cones (> 0; pushes only).
        n_facets: Edges of each polyhedral cone (>= 3).

    Attributes:
        joint_ids: The joints used (sorted), one *slot* each; ``jslot`` per link, ``pslot`` per
            point: the slot of the rigid body it moves with.
        edges, facets: Cone edges (S, m, 3) and facet normals ``d_k x d_k+1``, joint frames.
        tangents: Two unit tangents per point (S, 2, 3), joint frames.
        link_points: The points in their links' frames (S, 3), m.
        moving: Per link, the joints that move it (fewer than 4: always ambiguous).
        extent, centre, radius: Per link, RMS spread and bounding sphere (joint frame), m.
        bodies: Per slot, the names of its links.
    """

    def __init__(self, robot: Robot, surface: Surface, mu: float, n_facets: int = 8) -> None:
        from scipy.spatial import cKDTree

        if not (isinstance(n_facets, (int, np.integer)) and n_facets >= 3):
            raise InvalidParameter("n_facets", n_facets, "the cone needs >= 3 edges")
        self.robot, self.model = robot, robot.model
        self.surface = S = surface
        self.names = S.names
        self.mu = float(mu)
        self.joint_ids = np.unique(S.joints)
        self.jslot = np.searchsorted(self.joint_ids, S.joints)
        self.pslot = self.jslot[S.link]
        # read at the joints' own frames: LOCAL_WORLD_ALIGNED there is the joint's
        self.joint_frames = [joint_frame(robot, int(j)) for j in self.joint_ids]
        self._snap = robot.dynamics.at(robot.neutral(), jacobians=True)
        m = int(n_facets)
        self.edges = cone_generators(S.normals, self.mu, m)
        self.facets = cross(self.edges, self.edges[:, (np.arange(m) + 1) % m])
        self.tangents = np.ascontiguousarray(np.stack(tangent_basis(S.normals), axis=1))
        n_links = len(S.names)
        self.index = [np.flatnonzero(S.link == li) for li in range(n_links)]
        self.trees = [cKDTree(S.points[i]) for i in self.index]
        self.order = np.argsort(S.link, kind="stable")            # the same, as one array
        self.start = np.searchsorted(S.link[self.order], np.arange(n_links + 1))
        self.centre = np.array([S.points[i].mean(axis=0) for i in self.index])
        self.radius = np.array([np.sqrt(np.max(np.sum((S.points[i] - c) ** 2, axis=1)))
                                for i, c in zip(self.index, self.centre, strict=True)])
        self.extent = np.array([np.sqrt(np.mean(np.sum((S.points[i] - S.points[i].mean(0)) ** 2,
                                                       axis=1))) for i in self.index])
        self.link_points = S.in_link_frame(self.model, np.arange(len(S)))
        self.moving = np.array([self.model.joints[int(j)].idx_v + self.model.joints[int(j)].nv
                                for j in S.joints])
        self.bodies = [tuple(S.names[li] for li in range(n_links) if self.jslot[li] == s)
                       for s in range(len(self.joint_ids))]

    def __len__(self) -> int:
        return len(self.surface)

    def kinematics(self, q: np.ndarray) -> Kinematics:
        """The used joints at ``q`` from one kinematics pass of the Robot's snapshot."""
        snap = self._snap.update(q, jacobians=True)
        J = snap.jacobians(self.joint_frames, LWA)
        return Kinematics(np.ascontiguousarray(snap.rotations(self.joint_frames)),
                          np.ascontiguousarray(snap.translations(self.joint_frames)),
                          np.ascontiguousarray(J[:, :3]), np.ascontiguousarray(J[:, 3:]))

    def world(self, idx: np.ndarray, kin: Kinematics, d: np.ndarray | None = None
              ) -> np.ndarray:
        """World positions (P, 3) of points ``idx`` (or of joint-frame points ``d`` (P, 3) on
        their bodies)."""
        slot = self.pslot[idx]
        d = self.surface.points[idx] if d is None else d
        return np.einsum("pij,pj->pi", kin.R[slot], d) + kin.o[slot]

    def jacobians(self, slot: ArrayLike, kin: Kinematics, *, d: np.ndarray | None = None,
                  offset: np.ndarray | None = None, sigma: np.ndarray | None = None
                  ) -> np.ndarray:
        """Point Jacobians ``J_p`` (P, 3, nv), world axes, of points on the bodies ``slot`` (P,)
        given in their joints' frames (``d`` (P, 3), m) or as world offsets from the joints'
        origins (``offset`` (P, 3), m); each column over ``sigma`` (nv,) N m when given
        (whitened: ``J_p^T f / sigma`` is the torque in units of the noise)."""
        slot = np.atleast_1d(np.asarray(slot, np.int64))
        if offset is None:
            offset = np.einsum("pij,pj->pi", kin.R[slot], np.asarray(d, float).reshape(-1, 3))
        J = point_jacobians(np.ascontiguousarray(offset, float).reshape(-1, 3), slot,
                            kin.J_lin, kin.J_ang)
        return J if sigma is None else J / np.asarray(sigma, float)

    def world_edges(self, idx: np.ndarray, kin: Kinematics) -> np.ndarray:
        """Cone edges (P, m, 3) of points ``idx`` in world axes."""
        return self.edges[idx] @ kin.R[self.pslot[idx]].transpose(0, 2, 1)

    def scores(self, idx: np.ndarray, kin: Kinematics, r: np.ndarray, sigma: np.ndarray,
               at: np.ndarray | None = None, cell: float = 0.0
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Best push force (P, 3) in N (world axes), its cost ``|r / sigma - J_p^T f / sigma|^2``
        (P,) and world points (P, 3) of points ``idx``, or of the world points ``at`` (P, 3)
        with the bodies and cones of ``idx`` (:func:`.kernel.score_points`). ``cell > 0``: each
        sample moved along its tangent plane, at most ``cell`` m, to its cell's best point."""
        idx = np.asarray(idx, np.int64)
        slot = self.pslot[idx]
        if at is None:
            d = self.surface.points[idx]
        else:
            d = np.einsum("pji,pj->pi", kin.R[slot], at - kin.o[slot])      # joint frame
        return score_points(d, idx, slot, kin.R, kin.o, kin.J_lin, kin.J_ang,
                            np.ascontiguousarray(r, float), np.ascontiguousarray(sigma, float),
                            self.edges, self.facets, self.tangents, cell if at is None else 0.0)

    def point_fit(self, i: int, d_joint: np.ndarray, kin: Kinematics, r: np.ndarray,
                  sigma: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
        """Force (3,), cost and world point (3,) at one point ``d_joint`` (its joint's frame)
        with surface point ``i``'s body and cone."""
        f, c, p = score_points(np.asarray(d_joint, float).reshape(1, 3),
                               np.array([i], np.int64), self.pslot[[i]], kin.R, kin.o,
                               kin.J_lin, kin.J_ang, np.ascontiguousarray(r, float),
                               np.ascontiguousarray(sigma, float), self.edges, self.facets,
                               self.tangents, 0.0)
        return f[0], float(c[0]), p[0]

    def near(self, seeds: np.ndarray, radius: float) -> np.ndarray:
        """Surface points within ``radius`` m of the seeds, on the seeds' links (sorted)."""
        S = self.surface
        out: set[int] = set()
        for i in np.unique(seeds):
            li = int(S.link[i])
            out.update(int(x) for x in self.index[li][self.trees[li].query_ball_point(
                S.points[i], radius)])
        return np.array(sorted(out), int)
