"""Two simultaneous contacts: when one push does not explain the residual, and where the two are.

Two pushes ``f1`` at ``p1`` and ``f2`` at ``p2`` (N and m, world; on two rigid bodies) give
``tau_ext = J_1^T f1 + J_2^T f2``. Per event :func:`localize_two_contacts` tests one contact
against the noise (chi-square, window by window from both ends), localizes the single segments,
then the pair (:func:`pair_lsq`: both forces in their cones per sample), and flags what the
event's own evidence leaves open (``settings["pairs"]`` says why). docs/two-contacts.md has the
method, when a pair is identifiable, and the numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, Any

import numpy as np

from forceobs.checks import per_joint, positive
from forceobs.errors import InvalidParameter
from forceobs.observers.contact.core import ContactSurface, Kinematics, coarse_sample
from forceobs.observers.contact.detect import runs
from forceobs.observers.contact.localize import (
    ContactLocalizer,
    Localization,
    cone_lsq,
    filter_log,
    finish_localization,
    moving_average,
    settle_events,
)
from forceobs.observers.contact.settings import TwoContactSettings, with_options
from forceobs.observers.contact.surface import Surface

if TYPE_CHECKING:
    from forceobs.io.log import JointLog
    from forceobs.model.robot import Robot
    from forceobs.observers.contact.detect import Uncertainty

__all__ = ["PairScorer", "TwoContactLocalization", "free_directions", "localize_two_contacts",
           "pair_lsq"]


# ---------------------------------------------------------------------- the pair least squares
def pair_lsq(A1: np.ndarray, D1: np.ndarray, A2: np.ndarray, D2: np.ndarray, rw: np.ndarray,
             iterations: int = 12) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Both forces of two contacts, each in its friction cone, for many pairs at once.

    ``min || A1^T f1 + A2^T f2 - rw ||^2`` over ``f1 = D1^T l1, f2 = D2^T l2, l >= 0``.
    The unconstrained optimum (a 6x6 system) is the answer where both forces lie in their cones;
    elsewhere the blocks are solved in turn with :func:`cone_lsq` (exact per block, a convex
    problem, so the cost falls to the optimum; ``iterations`` rounds; the cost is then an upper
    bound of the optimum, within 1e-3 relative of it in the tests).

    Args:
        A1, A2: Noise-weighted point Jacobians transposed, ``(P, 3, nv)`` (``A^T f`` is the
            weighted torque), broadcast against each other.
        D1, D2: Cone edges ``(P, m, 3)``, ordered around each cone's axis.
        rw: Noise-weighted residual ``(nv,)``, or one per pair ``(P, nv)``.
        iterations: Block rounds for the pairs whose unconstrained optimum leaves a cone.

    Returns:
        ``f1 (P, 3)``, ``f2 (P, 3)`` and the cost ``(P,)``.
    """
    P = max(len(A1), len(A2), len(rw) if np.ndim(rw) == 2 else 1)
    A1 = np.broadcast_to(A1, (P, *A1.shape[1:]))
    A2 = np.broadcast_to(A2, (P, *A2.shape[1:]))
    D1 = np.broadcast_to(D1, (P, *D1.shape[1:]))
    D2 = np.broadcast_to(D2, (P, *D2.shape[1:]))
    M = np.concatenate([A1, A2], axis=1)                          # (P, 6, nv)
    H = M @ M.transpose(0, 2, 1)
    rw = np.broadcast_to(rw, (P, M.shape[2]))
    b = (M @ rw[..., None])[..., 0]
    tr = np.trace(H, axis1=1, axis2=2)
    f = np.linalg.solve(H + (1e-12 * tr + 1e-300)[:, None, None] * np.eye(6),
                        b[..., None])[..., 0]
    f1, f2 = f[:, :3].copy(), f[:, 3:].copy()
    out = ~(_in_cone(D1, f1) & _in_cone(D2, f2))
    if out.any():
        i = np.flatnonzero(out)
        H11, H22, H12 = H[i, :3, :3], H[i, 3:, 3:], H[i, :3, 3:]
        b1, b2 = b[i, :3], b[i, 3:]
        c0 = np.sum(rw[i] * rw[i], axis=1)
        g1 = np.zeros((len(i), 3))
        g2 = np.zeros((len(i), 3))
        live = np.arange(len(i))               # pairs still descending
        prev = np.full(len(i), c0)
        for _ in range(max(1, int(iterations))):
            L = live
            h12 = H12[L]
            g1[L], _ = cone_lsq(H11[L], b1[L] - (h12 @ g2[L][..., None])[..., 0], c0[L],
                                D1[i[L]])
            g2[L], _ = cone_lsq(H22[L], b2[L] - (g1[L][:, None, :] @ h12)[:, 0], c0[L],
                                D2[i[L]])
            x1, x2 = g1[L], g2[L]
            whole = (c0[L] - 2 * np.sum(b1[L] * x1 + b2[L] * x2, axis=1)
                     + np.einsum("pi,pij,pj->p", x1, H11[L], x1)
                     + 2 * np.einsum("pi,pij,pj->p", x1, h12, x2)
                     + np.einsum("pi,pij,pj->p", x2, H22[L], x2))
            # a pair whose cost no longer falls has converged (block descent on a convex
            # problem): it leaves the loop
            moving = prev[L] - whole > 1e-9 * c0[L]
            prev[L] = whole
            live = L[moving]
            if not len(live):
                break
        f1[i], f2[i] = g1, g2
    e = (f1[:, None, :] @ A1)[:, 0] + (f2[:, None, :] @ A2)[:, 0] - rw
    return f1, f2, np.sum(e * e, axis=1)


def _in_cone(D: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Whether each force lies in its polyhedral cone (edges ``D (P, m, 3)``, ordered)."""
    m = D.shape[1]
    k1 = (np.arange(m) + 1) % m
    fn = np.cross(D, D[:, k1])                                    # inward facet normals
    tol = 1e-9 * np.linalg.norm(f, axis=1)
    return ((fn @ f[:, :, None])[..., 0] >= -tol[:, None]).all(axis=1)


def free_directions(D: np.ndarray, f: np.ndarray, tol: float = 1e-7) -> np.ndarray:
    """The directions a cone-constrained optimum ``f`` can move along without leaving the face
    of its cone it lies on: an orthonormal basis ``(3, k)``, ``k`` = 3 inside the cone, 2 on a
    facet, 1 on an edge, 0 at the apex (the local Fisher information of a constrained least
    squares counts only these: an active face holds the other directions).

    Args:
        D: Cone edges ``(m, 3)``, ordered around its axis.
        f: The force ``(3,)`` (N).
        tol: Relative distance to a face under which it is active.
    """
    nf = float(np.linalg.norm(f))
    if nf <= 1e-9:
        return np.zeros((3, 0))
    Dn = D / np.linalg.norm(D, axis=1, keepdims=True)
    cos = Dn @ f / nf
    k = int(np.argmax(cos))
    if cos[k] > 1.0 - tol:                                        # along an edge
        return Dn[k][:, None]
    m = len(D)
    fn = np.cross(Dn, Dn[(np.arange(m) + 1) % m])                 # inward facet normals
    side = fn @ f / (np.linalg.norm(fn, axis=1) * nf)
    act = np.flatnonzero(side < tol)
    if not len(act):
        return np.eye(3)
    j = int(act[np.argmin(side[act])])
    basis, _ = np.linalg.qr(np.stack([Dn[j], Dn[(j + 1) % m]], axis=1))
    return basis


# ---------------------------------------------------------------------- scoring surface points
class PairScorer:
    """Whitened point Jacobians, cones and misfits of surface points at one configuration.

    Args:
        robot: The observer's model.
        surface: The candidate points.
        sigma: Residual noise per joint in N m (the misfits are normalised by it).
        mu: Friction coefficient of the cones (pushes only).
        n_facets: Edges of the polyhedral cones.
        core: The :class:`~.core.ContactSurface` of ``surface`` when one exists (shared).
    """

    def __init__(self, robot: Robot, surface: Surface, sigma: np.ndarray, mu: float,
                 n_facets: int = 8, core: ContactSurface | None = None) -> None:
        self.robot = robot
        self.surface = surface
        self.sigma = np.asarray(sigma, float)
        self.core = core if core is not None else ContactSurface(robot, surface, mu, n_facets)

    def at(self, q: np.ndarray) -> Kinematics:
        """The used joints' kinematics at ``q`` (:meth:`.ContactSurface.kinematics`)."""
        return self.core.kinematics(q)

    def terms(self, idx: np.ndarray, kin: Kinematics
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Whitened ``A = (S^-1 J_p)^T`` (P, 3, nv), world cone edges (P, m, 3) and world
        positions (P, 3) of surface points ``idx``."""
        c = self.core
        slot = c.pslot[idx]
        dw = np.einsum("pij,pj->pi", kin.R[slot], self.surface.points[idx])
        A = c.jacobians(slot, kin, offset=dw, sigma=self.sigma)
        return A, c.world_edges(idx, kin), dw + kin.o[slot]

    def single(self, idx: np.ndarray, kin: Kinematics, r: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Best single push at each point: force (P, 3), cost (P,), world position (P, 3)."""
        return self.core.scores(np.atleast_1d(idx), kin, r, self.sigma)

    def pair(self, i1: np.ndarray | int, i2: np.ndarray | int, kin: Kinematics, r: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Best pair of pushes for point pairs ``(i1, i2)`` (broadcast): ``f1, f2 (P, 3)``,
        cost (P,), world positions ``p1, p2 (P, 3)``."""
        a1 = np.atleast_1d(np.asarray(i1, int))
        a2 = np.atleast_1d(np.asarray(i2, int))
        A1, D1, p1 = self.terms(a1, kin)
        A2, D2, p2 = self.terms(a2, kin)
        f1, f2, c = pair_lsq(A1, D1, A2, D2, r / self.sigma)
        P = len(c)
        return f1, f2, c, np.broadcast_to(p1, (P, 3)), np.broadcast_to(p2, (P, 3))


#: The two-contact search's result is a :class:`~.localize.Localization` with a contacts axis.
TwoContactLocalization = Localization


# ---------------------------------------------------------------------- the batch
@dataclass
class _Fit:
    """A segment's answer: surface points (one or two), their evidence and the misfit."""

    idx: list[int]
    spread: list[float]
    alternatives: list[np.ndarray]
    cost: float = math.nan
    ambiguous: list[bool] = field(default_factory=lambda: [False, False])
    why: list[dict[str, Any]] = field(default_factory=lambda: [{}, {}])


class _TwoSearch:
    """The searches of :func:`localize_two_contacts` over one log (shared kinematics per sample)."""

    def __init__(self, robot: Robot, loc: ContactLocalizer, scorer: PairScorer,
                 Q: np.ndarray, R: np.ndarray, n_corr: float, *, stride: int, n_coarse: int,
                 radius: float, ambiguity_radius: float, ambiguity_chi2: float,
                 block: int, rng: np.random.Generator, force_sd_max: float = 0.5,
                 n_smooth: int = 1) -> None:
        self.robot, self.loc, self.scorer = robot, loc, scorer
        self.Q, self.R, self.n_corr = Q, R, n_corr
        self.stride, self.radius = stride, radius
        self.block = block
        self.ambiguity_radius, self.ambiguity_chi2 = ambiguity_radius, ambiguity_chi2
        # a point standard deviation of ambiguity_radius / 2 puts a point this far at
        # ambiguity_chi2: a rival nearer than that is the local uncertainty's business
        self.far_distance = 0.5 * ambiguity_radius * math.sqrt(ambiguity_chi2)
        self.force_sd_max = force_sd_max
        self.n_smooth = n_smooth
        S = scorer.surface
        self.S = S
        self.core = core = scorer.core
        self.coarse = coarse_sample(len(S), n_coarse, rng)
        self._kin: dict[int, Kinematics] = {}
        self.body = np.asarray(S.joints)                  # links of one joint: one rigid body
        self.moving, self.extent = core.moving, core.extent

    # ------------------------------------------------------------------ helpers
    def forget(self) -> None:
        """Drop the kinematics kept for the event's samples (the next event needs others)."""
        self._kin.clear()

    def kin(self, k: int) -> Kinematics:
        if k not in self._kin:
            self._kin[k] = self.scorer.at(self.Q[k])
        return self._kin[k]

    def samples(self, a: int, b: int) -> np.ndarray:
        return np.arange(a, b, self.stride)

    def distinct(self, idx: np.ndarray, acc: np.ndarray, n: int, d: float = 0.02) -> np.ndarray:
        """The best ``n`` of ``idx`` at least ``d`` apart (on one link)."""
        S = self.S
        picked: list[int] = []
        for i in idx[np.argsort(acc)]:
            if all(S.link[i] != S.link[j] or np.linalg.norm(S.points[i] - S.points[j]) > d
                   for j in picked):
                picked.append(int(i))
                if len(picked) >= n:
                    break
        return np.array(picked, int)

    def _scale(self, a: int, b: int) -> float:
        return (b - a) / max(1, len(self.samples(a, b)))

    # ------------------------------------------------------------------ single contact
    def grower(self) -> _Grower:
        """A fresh :class:`_Grower` on this log."""
        return _Grower(self)

    def single(self, a: int, b: int) -> tuple[int, np.ndarray, np.ndarray]:
        """The best fixed single point on samples ``a:b``: its index, and the candidates with
        their misfits summed over the samples."""
        g = _Grower(self)
        g.add(a, b)
        return g.best, g.cand, g.cand_acc

    def refined_misfit(self, points: np.ndarray, a: int, b: int) -> tuple[int, float]:
        """The least misfit over ``a:b`` of ``points`` with each sample standing for its cell
        (:meth:`ContactLocalizer.event_point`), and that point."""
        idx, acc = self.loc.event_point(self.Q[a:b], self.R[a:b], points, self.scorer.sigma,
                                        radius=1e-9, stride=self.stride)
        i = int(np.argmin(acc))
        return int(idx[i]), float(acc[i])

    # ------------------------------------------------------------------ the pair
    def pair_acc(self, fixed: int, cand: np.ndarray, a: int, b: int, fixed_first: bool,
                 coarse: bool = False, free: bool = False) -> np.ndarray:
        """Misfit summed over ``a:b`` of the pairs (fixed, each candidate) (every second
        strided sample when ``coarse``); with ``block`` samples per block, each force held in
        its link's frame over a block (unless ``free``)."""
        ks = self.samples(a, b)[::2 if coarse else 1]
        if self.block <= 1 or free:
            return self.pair_forces(fixed, cand, a, b, fixed_first, ks)[0]
        acc = np.zeros(len(cand))
        i1, i2 = (fixed, cand) if fixed_first else (cand, fixed)
        sc = self.scorer
        a1 = np.atleast_1d(np.asarray(i1, int))
        a2 = np.atleast_1d(np.asarray(i2, int))
        for k0 in range(a, b, self.block):
            kb = ks[(ks >= k0) & (ks < k0 + self.block)]
            if not len(kb):
                continue
            A1: list[np.ndarray] = []
            A2: list[np.ndarray] = []
            rw: list[np.ndarray] = []
            for k in kb:
                kin = self.kin(int(k))
                for idx, out in ((a1, A1), (a2, A2)):
                    A, _, _ = sc.terms(idx, kin)
                    out.append(kin.R[self.core.pslot[idx]].transpose(0, 2, 1) @ A)  # body axes
                rw.append(self.R[k] / sc.sigma)
            _, _, c = pair_lsq(np.concatenate(A1, axis=2), self.core.edges[a1],
                               np.concatenate(A2, axis=2), self.core.edges[a2],
                               np.concatenate(rw))
            acc += c
        return acc * (b - a) / max(1, len(ks))

    def pair_forces(self, fixed: int, cand: np.ndarray, a: int, b: int, fixed_first: bool,
                    ks: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Misfit summed over ``a:b`` of the pairs (fixed, each candidate), both forces free
        per sample in their cones, and the mean force magnitude of each of the pair (P, 2) in
        N (first, second)."""
        ks = self.samples(a, b) if ks is None else ks
        acc = np.zeros(len(cand))
        mag = np.zeros((len(cand), 2))
        i1, i2 = (fixed, cand) if fixed_first else (cand, fixed)
        for k in ks:
            f1, f2, c, _, _ = self.scorer.pair(i1, i2, self.kin(int(k)), self.R[k])
            acc += c
            mag[:, 0] += np.linalg.norm(f1, axis=1)
            mag[:, 1] += np.linalg.norm(f2, axis=1)
        return acc * (b - a) / max(1, len(ks)), mag / max(1, len(ks))

    def profile(self, moving: int, cand: np.ndarray, acc: np.ndarray, mag: np.ndarray
                ) -> tuple[float, np.ndarray]:
        """The evidence around a point of the pair with the other held (:meth:`search_local`'s
        candidates ``cand``: its link within ``radius``, their misfits ``acc`` and the pair's
        mean force magnitudes ``mag (P, 2)``), each weighted by its likelihood relative to the
        best. Returns the evidence-weighted RMS distance to the point (m) and the
        evidence-weighted RMS relative change of each force's mean magnitude, ``(2,)``."""
        S = self.S
        if not (cand == moving).any():
            return 0.0, np.zeros(2)
        i0 = int(np.flatnonzero(cand == moving)[0])
        w = np.exp(-0.5 * (acc - acc.min()) / self.n_corr)
        w /= w.sum()
        d2 = np.sum((S.points[cand] - S.points[moving]) ** 2, axis=1)
        m0 = np.maximum(mag[i0], 1e-9)
        rel = mag / m0 - 1.0
        return float(np.sqrt(w @ d2)), np.sqrt(w @ (rel * rel))

    def single_acc(self, cand: np.ndarray, segs: list[tuple[int, int]]) -> np.ndarray:
        """Single-contact misfit of each candidate summed over the segments ``segs``."""
        acc = np.zeros(len(cand))
        for a, b in segs:
            ks = self.samples(a, b)
            part = np.zeros(len(cand))
            for k in ks:
                part += self.scorer.single(cand, self.kin(int(k)), self.R[k])[1]
            acc += part * (b - a) / max(1, len(ks))
        return acc

    def other_bodies(self, i: int, cand: np.ndarray) -> np.ndarray:
        return cand[self.body[self.S.link[cand]] != self.body[self.S.link[i]]]

    def search_global(self, fixed: int, a: int, b: int) -> tuple[int, np.ndarray, np.ndarray]:
        """The best partner of ``fixed`` on ``a:b`` over the coarse surface of the other
        bodies, then near the best few; the candidates and their misfits."""
        cand = self.other_bodies(fixed, self.coarse[::2])
        acc = self.pair_acc(fixed, cand, a, b, True, coarse=True)
        seeds = self.distinct(cand, acc, 8)
        fine = self.other_bodies(fixed, self.core.near(seeds, self.radius))
        acc2 = self.pair_acc(fixed, fine, a, b, True)
        return int(fine[np.argmin(acc2)]), np.concatenate([cand, fine]), np.concatenate(
            [acc, acc2])

    def search_local(self, moving: int, fixed: int, a: int, b: int, moving_first: bool,
                     prior: list[tuple[int, int]], free: bool = False
                     ) -> tuple[int, np.ndarray, np.ndarray, np.ndarray | None]:
        """The point near ``moving`` that pairs best with ``fixed`` on ``a:b``, its misfit
        over the segment ``prior`` where it was alone added (the point stays put): the best,
        the candidates, their misfits and (forces free per sample: no ``block``, or ``free``)
        the pairs' mean force magnitudes (P, 2)."""
        cand = self.other_bodies(fixed, self.core.near(np.array([moving]), self.radius))
        if not len(cand):
            return moving, np.array([moving]), np.zeros(1), None
        mag = None
        if self.block <= 1 or free:
            acc, mag = self.pair_forces(fixed, cand, a, b, not moving_first)
        else:
            acc = self.pair_acc(fixed, cand, a, b, not moving_first)
        acc = acc + self.single_acc(cand, prior)
        return int(cand[np.argmin(acc)]), cand, acc, mag

    def fit_pair(self, a: int, b: int, first: int | None, second: int | None,
                 prior_first: list[tuple[int, int]], prior_second: list[tuple[int, int]]
                 ) -> _Fit:
        """Both points on ``a:b`` from what the neighbouring single segments found (on their
        segments ``prior_*``), and what cannot be told apart (:meth:`information`,
        :meth:`rivals`)."""
        priors = [prior_first, prior_second]
        swap = False
        if first is None and second is None:       # both began together: the dominant first
            first, _, _ = self.single(a, b)
        elif first is None:
            first, second, swap = second, None, True
            priors = priors[::-1]
        assert first is not None
        if second is None or self.body[self.S.link[second]] == self.body[self.S.link[first]]:
            if second is not None:           # the end segment's contact is the first one's
                priors[0] = priors[0] + priors[1]
            second, _, _ = self.search_global(first, a, b)
            priors[1] = []
        done = False
        near: list[tuple[np.ndarray, np.ndarray, np.ndarray | None]] = []
        for _ in range(3):                         # each near itself with the other held
            f_new, c1, a1, m1 = self.search_local(first, second, a, b, True, priors[0])
            s_new, c2, a2, m2 = self.search_local(second, f_new, a, b, False, priors[1])
            near = [(c1, a1, m1), (c2, a2, m2)]
            if (f_new, s_new) == (first, second):
                done = True
                break
            first, second = f_new, s_new
        pts = [first, second]
        info, force_noise, _ = self.information(pts, a, b, priors)
        cov = _inverse(info)
        # the evidence around each point with the other held at its final place (the last
        # round's candidates when it moved neither)
        if not done or any(m is None for _, _, m in near):
            near = [self.search_local(first, second, a, b, True, priors[0], free=True)[1:],
                    self.search_local(second, first, a, b, False, priors[1], free=True)[1:]]
        prof = []
        for s, (c, acc, mag) in enumerate(near):
            assert mag is not None
            prof.append(self.profile(pts[s], c, acc, mag))
        spreads, alts, amb, why = [], [], [], []
        for s in (0, 1):
            li = int(self.S.link[pts[s]])
            blk = cov[2 * s:2 * s + 2, 2 * s:2 * s + 2]
            sd_lin = float(np.sqrt(np.max(np.linalg.eigvalsh(blk)))) \
                if np.isfinite(blk).all() else math.inf
            sd = prof[s][0]
            # the force magnitude: the noise over the smoothing window, and how it changes
            # with either point over its evidence
            f_sd = math.sqrt(force_noise[s] ** 2 + prof[0][1][s] ** 2 + prof[1][1][s] ** 2)
            margin, al, far_sd = self.rivals(s, pts, a, b, priors[s])
            few = bool(self.moving[li] < 4)
            reasons = {"point_sd": sd, "point_sd_linear": sd_lin if math.isfinite(sd_lin)
                       else None, "force_sd": f_sd if math.isfinite(f_sd) else None,
                       "rival_chi2": margin if math.isfinite(margin) else None,
                       "few_joints": few}
            flag = (sd > 0.5 * self.ambiguity_radius or not f_sd <= self.force_sd_max
                    or margin < self.ambiguity_chi2 or few)
            # the uncertainty: the evidence's spread, the rivals' when they explain as well,
            # at least the link's RMS radius where few joints move it
            sp = max(sd, far_sd)
            if few:
                sp = max(sp, float(self.extent[li]))
            amb.append(bool(flag))
            spreads.append(sp)
            alts.append(al)
            why.append(reasons)
        cost = float(self.pair_acc(first, np.array([second]), a, b, True, free=True)[0])
        order = [1, 0] if swap else [0, 1]
        return _Fit([pts[i] for i in order], [spreads[i] for i in order],
                    [alts[i] for i in order], cost, [amb[i] for i in order],
                    [why[i] for i in order])

    def information(self, pts: list[int], a: int, b: int,
                    priors: list[list[tuple[int, int]]]) -> tuple[np.ndarray, list[float], int]:
        """The Fisher information of the pair's four tangent coordinates over ``a:b`` (each
        point also alone on its segments ``priors[s]``), the forces profiled out per sample along
        the cone faces they lie on (:func:`free_directions`): ``I (4, 4)`` in 1/m^2, per slot
        the median relative noise of the force magnitude, and the samples used. The linear
        information misses the inactive cones that bound the valleys: :meth:`profile` gives
        the evidence (docs/two-contacts.md, "The linear information is not enough")."""
        sc = self.scorer

        def grads(i: int, kin: Kinematics, f: np.ndarray) -> np.ndarray:
            s = int(self.core.pslot[i])
            T = kin.R[s] @ self.core.tangents[i].T                  # (3, 2) world tangents
            return (kin.J_ang[s] / sc.sigma[None, :]).T @ np.cross(T.T, f).T  # (nv, 2)

        def profiled(G: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            Fp = np.linalg.pinv(F) if F.shape[1] else np.zeros((0, len(G)))
            PG = G - F @ (Fp @ G)
            return PG.T @ PG, Fp

        info = np.zeros((4, 4))
        rows: list[tuple[np.ndarray, ...]] = []
        ks = self.samples(a, b)
        w = self._scale(a, b) / self.n_corr
        one = [np.array([pts[0]]), np.array([pts[1]])]
        for k in ks:
            kin = self.kin(int(k))
            A1, D1, _ = sc.terms(one[0], kin)
            A2, D2, _ = sc.terms(one[1], kin)
            f1, f2, _ = pair_lsq(A1, D1, A2, D2, self.R[k] / sc.sigma)
            G = np.hstack([grads(pts[0], kin, f1[0]), grads(pts[1], kin, f2[0])])
            E1, E2 = free_directions(D1[0], f1[0]), free_directions(D2[0], f2[0])
            I_k, Fp = profiled(G, np.hstack([A1[0].T @ E1, A2[0].T @ E2]))
            info += w * I_k
            rows.append((G, Fp, E1, E2, f1[0], f2[0]))
        for s in (0, 1):
            for a0, b0 in priors[s]:
                w0 = self._scale(a0, b0) / self.n_corr
                for k in self.samples(a0, b0):
                    kin = self.kin(int(k))
                    A, D, _ = sc.terms(one[s], kin)
                    rw = self.R[k] / sc.sigma
                    f, _ = cone_lsq(A @ A.transpose(0, 2, 1), A @ rw, float(rw @ rw), D)
                    I_k, _ = profiled(grads(pts[s], kin, f[0]),
                                      A[0].T @ free_directions(D[0], f[0]))
                    info[2 * s:2 * s + 2, 2 * s:2 * s + 2] += w0 * I_k
        noise = min(1.0, self.n_corr / max(1, self.n_smooth))    # the smoothing's average
        ratio: list[list[float]] = [[], []]
        for _, Fp, E1, E2, f1, f2 in rows:
            C = noise * (Fp @ Fp.T)
            k1 = E1.shape[1]
            for s, (E, f, sl) in enumerate(((E1, f1, slice(0, k1)), (E2, f2, slice(k1, None)))):
                nf = float(np.linalg.norm(f))
                if nf <= 1e-9:
                    continue
                v = E.T @ (f / nf)
                ratio[s].append(float(np.sqrt(max(v @ C[sl, sl] @ v, 0.0))) / nf)
        med = [float(np.median(x)) if x else math.inf for x in ratio]
        return info, med, len(rows)

    def rivals(self, s: int, pts: list[int], a: int, b: int, prior: list[tuple[int, int]]
               ) -> tuple[float, np.ndarray, float]:
        """The best far rival of point ``s`` (another body, or its own beyond
        ``far_distance``; the other point held on ``a:b``, alone on ``prior``): its misfit over
        the estimate's in -2 log-likelihood, the world points (middle sample) of the rivals
        within ``ambiguity_chi2`` (best first, at most 5) and their weighted RMS distance (m)."""
        S = self.S
        fixed, moving = pts[1 - s], pts[s]
        km = (a + b) // 2
        kin = self.kin(int(km))

        def far_of(cand: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            pw = self.core.world(cand, kin)
            p0 = self.core.world(np.array([moving]), kin)[0]
            d = np.linalg.norm(pw - p0, axis=1)
            other = self.body[S.link[cand]] != self.body[S.link[moving]]
            return other | (d > self.far_distance), d

        def acc_of(cand: np.ndarray, every: int) -> np.ndarray:
            cand = np.concatenate([cand, [moving]])
            acc = self.pair_forces(fixed, cand, a, b, s == 1, self.samples(a, b)[::every])[0]
            return acc + self.single_acc(cand, prior)

        cand = self.other_bodies(fixed, self.coarse)
        far, _ = far_of(cand)
        cand = cand[far]
        if not len(cand):
            return math.inf, np.zeros((0, 3)), 0.0
        acc = acc_of(cand, 4)
        seeds = self.distinct(cand, acc[:-1], 6)
        fine = self.other_bodies(fixed, self.core.near(seeds, self.radius))
        far, _ = far_of(fine)
        fine = np.union1d(fine[far], seeds)
        acc = acc_of(fine, 2)
        chi = (acc[:-1] - acc[-1]) / self.n_corr
        good = chi < self.ambiguity_chi2
        alts = np.zeros((0, 3))
        spread = 0.0
        if good.any():
            _, d = far_of(fine[good])
            wgt = np.exp(-0.5 * np.maximum(chi[good], 0.0))
            spread = float(np.sqrt(np.sum(wgt * d * d) / wgt.sum()))
            order = np.argsort(chi[good])[:5]
            alts = self.core.world(fine[good][order], kin)
        return float(chi.min()), alts, spread

    def evidence(self, best: int, idx: np.ndarray, acc: np.ndarray, a: int, b: int
                 ) -> tuple[float, np.ndarray]:
        """Evidence-weighted RMS distance around ``best`` (another link counts as 1 m) and the
        world points of other bodies, or of the same link more than twice
        ``ambiguity_radius`` away, that explain the samples as well."""
        S = self.S
        idx, first = np.unique(idx, return_index=True)
        acc = acc[first]
        ll = acc / self.n_corr                        # -2 log-likelihood (up to a constant)
        w = np.exp(-0.5 * (ll - ll.min()))
        w /= w.sum()
        same = S.link[idx] == S.link[best]
        d2 = np.sum((S.points[idx] - S.points[best]) ** 2, axis=1)
        spread = float(np.sqrt(np.sum(w * np.where(same, d2, 1.0))))
        li = int(S.link[best])
        if self.moving[li] < 4:
            spread = max(spread, float(self.extent[li]))
        i0 = int(np.flatnonzero(idx == best)[0]) if (idx == best).any() else None
        ref = ll[i0] if i0 is not None else ll.min()
        far = ~same | (d2 > (2 * self.ambiguity_radius) ** 2)
        other = ((self.body[S.link[idx]] != self.body[li]) | (same & far)) & \
            (ll <= ref + self.ambiguity_chi2)
        alts = np.zeros((0, 3))
        if other.any():
            k = (a + b) // 2
            _, _, pos = self.scorer.single(idx[other], self.kin(int(k)), self.R[k])
            alts = pos[np.argsort(ll[other])][:5]
        return spread, alts


def _inverse(info: np.ndarray) -> np.ndarray:
    """The inverse of an information matrix; infinite where it is singular (a direction the
    data do not determine)."""
    lam, V = np.linalg.eigh(info)
    if not lam[0] > 1e-12 * max(lam[-1], 1e-300):
        return np.full_like(info, math.inf)
    return (V / lam) @ V.T


class _Grower:
    """The best fixed single point over a growing set of samples (added in any order): the
    coarse surface and the neighbourhoods of its best points, with their misfits accumulated."""

    def __init__(self, search: _TwoSearch) -> None:
        self.s = search
        self.coarse_acc = np.zeros(len(search.coarse))
        self.cand = np.zeros(0, int)
        self.cand_acc = np.zeros(0)
        self.ks: list[int] = []
        self.best = -1

    def add(self, a: int, b: int) -> None:
        s = self.s
        sc = s.scorer
        st = s.stride
        ks = [k for k in range(a, b) if k % st == 0] or [a]
        for k in ks:
            kin = s.kin(k)
            self.coarse_acc += sc.single(s.coarse, kin, s.R[k])[1] * st
            if len(self.cand):
                self.cand_acc += sc.single(self.cand, kin, s.R[k])[1] * st
        self.ks += ks
        seeds = s.distinct(np.concatenate([s.coarse, self.cand]),
                           np.concatenate([self.coarse_acc, self.cand_acc]), 8)
        new = np.setdiff1d(s.core.near(seeds, s.radius), self.cand)
        if len(new):
            acc = np.zeros(len(new))
            for k in self.ks:
                acc += sc.single(new, s.kin(k), s.R[k])[1] * st
            self.cand = np.concatenate([self.cand, new])
            self.cand_acc = np.concatenate([self.cand_acc, acc])
        self.best = int(self.cand[np.argmin(self.cand_acc)])

    def top(self, n: int = 3) -> np.ndarray:
        return self.s.distinct(self.cand, self.cand_acc, n, d=0.004)

    def evidence(self) -> tuple[np.ndarray, np.ndarray]:
        return (np.concatenate([self.s.coarse, self.cand]),
                np.concatenate([self.coarse_acc, self.cand_acc]))


def localize_two_contacts(robot: Robot, log: JointLog, links: list[str] | None = None,  # noqa: PLR0913
                          settings: TwoContactSettings | None = None, *,
                          residual: np.ndarray | None = None, detected: np.ndarray | None = None,
                          detection: str = "model", uncertainty: Uncertainty | None = None,
                          surface: Surface | None = None, progress: bool = False, noise: Any = None,
                          n_sigma: float = 4.0, **options: Any) -> Localization:
    """Up to two simultaneous contacts at every sample of a log (method: the module doc and
    docs/two-contacts.md).

    Args:
        robot: The observer's model.
        log: The :class:`~forceobs.JointLog`.
        links: Candidate links (default every link with collision geometry).
        residual: The momentum residual (N, nv) (default: computed with ``gain``/``friction``).
        detected: Contact flags (N,); default from ``detection`` as in
            :func:`~forceobs.observers.contact.localize.filter_log`.
        settings: The :class:`~.settings.TwoContactSettings` (default its defaults); keyword
            ``options`` replace single fields (``window=0.1``).
        detection, uncertainty: ``"model"`` (uncertainty-aware thresholds) or ``"constant"``
            (``max_j |r_j| > threshold``, N m).
        surface: The candidate surface (sampled at ``spacing`` unless given).
        noise, n_sigma: The model detection's noise and margin (as for
            :func:`~.localize.filter_log`).
        progress: Progress bar on stderr (only on a terminal).

    Returns:
        A :class:`~.localize.Localization` with a contacts axis of 2.

    Raises:
        InvalidParameter: A bad option (named with what to pass instead).
    """
    from scipy.stats import chi2

    from forceobs.observers import estimate_residual
    from forceobs.observers.contact.detect import detect_in_residual as detect_alarms
    from forceobs.observers.contact.detect import noise_sigma
    from forceobs.observers.contact.detect import thresholds as model_thresholds

    st = with_options(settings or TwoContactSettings(), options)
    (threshold, noise_std, gain, friction, method, torque_hold, mu, spacing, window, alpha,
     misfit_floor, min_windows, stride, n_coarse, radius, ambiguity_radius, ambiguity_chi2,
     force_sd_max, block, force_smoothing, seed) = (getattr(st, f.name) for f in fields(st))
    log.validate(robot)
    n, nv = len(log.t), robot.nv
    if detection not in ("model", "constant"):
        raise InvalidParameter("detection", detection, "use 'model' (uncertainty-aware "
                               "thresholds) or 'constant' (max |r| > threshold)")
    for name, val, hint in (("window", window, "a window > 0 s, e.g. 0.05"),
                            ("alpha", alpha, "a probability in (0, 1), e.g. 1e-4"),
                            ("misfit_floor", misfit_floor, "a factor >= 1, e.g. 1.5"),
                            ("radius", radius, "a distance > 0 m, e.g. 0.03"),
                            ("ambiguity_radius", ambiguity_radius, "a distance > 0 m"),
                            ("ambiguity_chi2", ambiguity_chi2, "a margin > 0, e.g. 9"),
                            ("force_sd_max", force_sd_max, "a fraction > 0, e.g. 0.5"),):
        positive(name, val, hint)
    if not alpha < 1:
        raise InvalidParameter("alpha", alpha, "a probability in (0, 1), e.g. 1e-4")
    if misfit_floor < 1:
        raise InvalidParameter("misfit_floor", misfit_floor, "a factor >= 1, e.g. 1.5")
    for name, ival in (("min_windows", min_windows), ("stride", stride),
                       ("n_coarse", n_coarse)):
        if not (isinstance(ival, (int, np.integer)) and ival >= 1):
            raise InvalidParameter(name, ival, "an integer >= 1")
    if not (isinstance(block, (int, float)) and math.isfinite(block) and block >= 0):
        raise InvalidParameter("block", block, "a time >= 0 s, e.g. 0.1 (0: forces free per "
                               "sample)")
    if not (isinstance(force_smoothing, (int, float)) and force_smoothing >= 0):
        raise InvalidParameter("force_smoothing", force_smoothing, "a window >= 0 s, e.g. 0.02")
    if n < 2:
        raise InvalidParameter("log", n, "needs at least 2 samples")
    if residual is None:
        residual = estimate_residual(robot, log, gain=gain, friction=friction, method=method,
                                     torque_hold=torque_hold)
    residual = np.asarray(residual, float)
    if residual.shape != (n, nv):
        raise InvalidParameter("residual", residual.shape, f"needs shape ({n}, {nv})")
    sigma = None if noise_std is None else per_joint("noise_std", noise_std, nv, bound="> 0",
                                                     unit="N m")
    detected_in = detected
    if detected is None and detection == "model":
        th = model_thresholds(robot, log, residual, gain=gain, friction=friction,
                              method=method, torque_hold=torque_hold, uncertainty=uncertainty,
                              noise=noise, n_sigma=n_sigma)
        detected = detect_alarms(residual, th).detected
        if sigma is None:
            sigma = np.asarray(th.sigma, float)
    elif detected is None:
        thr = per_joint("threshold", threshold, nv, bound="> 0", unit="N m")
        detected = (np.abs(residual) > thr).any(axis=1)
    if sigma is None:
        sigma = noise_sigma(residual, log.t, gain, method)
    sigma = np.maximum(np.asarray(sigma, float), 1e-6)
    detected = np.asarray(detected, bool)
    if detected.shape != (n,):
        raise InvalidParameter("detected", detected.shape, f"needs shape ({n},)")
    # the misfit the surface's resolution leaves: on a noise-free log the measured noise is
    # rounding, and every push would fail the one-contact test. Only there: where a joint's
    # noise is above it the noise is real, and the test's floor of 1.5 holds the resolution
    floor = resolution_noise(residual[detected], surface.spacing if surface is not None
                             else spacing)
    if (sigma < floor).all():
        sigma = np.full_like(sigma, floor)
    else:
        floor = 0.0
    loc = ContactLocalizer(robot, links, surface=surface, spacing=spacing, mu=mu,
                           noise_std=sigma, gain=gain, friction=friction, method=method,
                           torque_hold=torque_hold, seed=seed)
    S = loc.surface
    scorer = PairScorer(robot, S, sigma, loc.mu, core=loc.core)
    h = float(np.median(np.diff(log.t)))
    K = float(np.min(np.atleast_1d(gain)))
    n_corr = max(1.0, 1.0 / (K * h))
    search = _TwoSearch(robot, loc, scorer, log.q, residual, n_corr, stride=int(stride),
                        n_coarse=int(n_coarse), radius=float(radius),
                        ambiguity_radius=float(ambiguity_radius),
                        ambiguity_chi2=float(ambiguity_chi2),
                        block=int(round(block / h)) if block > 0 else 0,
                        rng=np.random.default_rng(seed), force_sd_max=float(force_sd_max),
                        n_smooth=int(round(force_smoothing / h)) | 1)
    n_contacts, single_misfit = np.zeros(n, int), np.full(n, np.nan)
    out = Localization(
        log.t.copy(), detected.copy(), np.full((n, 2), -1), list(S.names),
        np.full((n, 2, 3), np.nan), np.full((n, 2, 3), np.nan), np.zeros((n, 2, 3)),
        np.full((n, 2), np.nan), np.zeros((n, 2), bool), np.full(n, np.nan), residual,
        n_contacts=n_contacts, single_misfit=single_misfit)
    m = max(int(round(window / h)), 2 * int(stride))
    starts, stops = runs(detected)
    events = list(zip(starts.tolist(), stops.tolist(), strict=True))
    it: Any = events
    if progress:
        import sys

        from tqdm import tqdm

        it = tqdm(events, file=sys.stderr, unit="event", desc="localize --contacts 2",
                  disable=not sys.stderr.isatty())
    def limit(n_samples: int, n_free: int, n_point: int) -> float:
        """The misfit one (two) contact(s) stay under with probability 1 - alpha."""
        dof = max(1.0, (nv - n_free) * n_samples / n_corr - n_point)
        return misfit_floor * float(chi2.ppf(1 - alpha, dof))

    singles: list[tuple[int, int]] = []
    pairs: list[dict[str, Any]] = []
    for a, b in it:
        # 1. one or two: a single point held since the event began, grown window by window,
        # until it no longer explains the residual; the same from the event's end backwards
        fwd = search.grower()
        c = b
        k = a
        while k < b:
            e = min(b, k + m)
            fwd.add(k, e)
            _, T = search.refined_misfit(fwd.top(), a, e)
            single_misfit[k:e] = T / n_corr / limit(e - a, 3, 2)
            if T / n_corr > limit(e - a, 3, 2) and k > a:
                c = k
                break
            if T / n_corr > limit(e - a, 3, 2):       # the first window already fails
                c = a
                break
            k = e
        if c == b:                                   # one contact over the whole event
            singles.append((a, b))
            search.forget()
            continue
        bwd = search.grower()
        d = a
        k = b
        while k > c:
            s0 = max(c, k - m)
            bwd.add(s0, k)
            _, T = search.refined_misfit(bwd.top(), s0, b)
            single_misfit[s0:k] = T / n_corr / limit(b - s0, 3, 2)
            if T / n_corr > limit(b - s0, 3, 2):
                d = k
                break
            k = s0
        if d <= c:                # the single one of the end reaches back to the failure
            d = c
        # the growers saw the window that failed: the single segments by themselves again
        fwd, bwd = search.grower(), search.grower()
        if c > a:
            fwd.add(a, c)
        if d < b:
            bwd.add(d, b)
        mid = search.grower()
        mid.add(c, d)
        _, T = search.refined_misfit(mid.top(), c, d) if d > c else (0, 0.0)
        if d > c:
            single_misfit[c:d] = T / n_corr / limit(d - c, 3, 2)
        if d - c < min_windows * m or T / n_corr <= limit(d - c, 3, 2):
            # the middle is one contact by itself (it moved, or a short second one): three
            # single segments
            for g, s0, s1 in ((fwd, a, c), (mid, c, d), (bwd, d, b)):
                if s1 > s0:
                    _write_single(out, search, s0, s1, g, slot=0)
            search.forget()
            continue
        first = search.refined_misfit(fwd.top(), a, c)[0] if c > a else None
        second = search.refined_misfit(bwd.top(), d, b)[0] if d < b else None
        fit = search.fit_pair(c, d, first, second, [(a, c)] if c > a else [],
                              [(d, b)] if d < b else [])
        if fit.cost / n_corr > limit(d - c, 6, 4):
            fit.ambiguous = [True, True]          # two do not explain it either
        _write_pair(out, search, c, d, fit)
        pairs.append({"start": float(log.t[c]), "end": float(log.t[d - 1]),
                      "links": [S.names[int(S.link[i])] for i in fit.idx],
                      "ambiguous": [bool(x) for x in fit.ambiguous],
                      "misfit": fit.cost / n_corr / limit(d - c, 6, 4), "why": fit.why})
        for s in (0, 1):
            if len(fit.alternatives[s]):
                out.alternatives[(c, d, s)] = fit.alternatives[s]
        bodies = [search.body[S.link[i]] for i in fit.idx]
        if c > a:
            same = search.body[S.link[first]] == bodies[0] if first is not None else False
            _write_single(out, search, a, c, fwd, slot=0, point=fit.idx[0] if same else None,
                          fit=(fit.spread[0], fit.ambiguous[0]) if same else None)
        if d < b:
            # the contact left at the end: the slot of the pair's point on its body
            assert second is not None
            body = search.body[S.link[second]]
            slot = 1 if (body == bodies[1] and body != bodies[0]) else 0
            _write_single(out, search, d, b, bwd, slot=slot,
                          point=fit.idx[slot] if body == bodies[slot] else None,
                          fit=(fit.spread[slot], fit.ambiguous[slot]) if body == bodies[slot]
                          else None)
        search.forget()
    if singles:
        # an event that is one contact throughout gets the single-contact localizer's answer
        # (its event search, refinement and ambiguity), exactly what `localize` gives it
        run = filter_log(robot, log, links, residual=residual, detected=detected_in,
                         detection=detection, uncertainty=uncertainty, surface=S, mu=loc.mu,
                         noise_std=noise_std, threshold=threshold, gain=gain, friction=friction,
                         method=method, torque_hold=torque_hold, seed=seed)
        settle_events(run, singles, force_smoothing=0.0)
        one = finish_localization(run)
        for a, b in singles:
            out.link[a:b, 0] = one.link[a:b]
            out.point_link[a:b, 0] = one.point_link[a:b]
            out.point_world[a:b, 0] = one.point_world[a:b]
            out.force[a:b, 0] = one.force[a:b]
            out.uncertainty[a:b, 0] = one.uncertainty[a:b]
            out.ambiguous[a:b, 0] = one.ambiguous[a:b]
            out.cost[a:b] = one.cost[a:b]
            n_contacts[a:b] = np.where(one.link[a:b] >= 0, 1, 0)
    if force_smoothing > 0:
        _smooth(out, int(round(force_smoothing / h)) | 1)
    out.settings = {"contacts": 2, "links": list(S.names), "mu": loc.mu, "detection": detection,
                    "spacing": S.spacing, "noise_std": sigma.tolist(),
                    "resolution_noise": floor, "window": window,
                    "alpha": alpha, "misfit_floor": misfit_floor, "min_windows": int(min_windows),
                    "n_corr": n_corr, "ambiguity_radius": ambiguity_radius, "block": block,
                    "ambiguity_chi2": ambiguity_chi2, "force_sd_max": force_sd_max,
                    "pairs": pairs}
    return out


#: Lever in m that turns the residual into the force of :func:`resolution_noise`: a point known
#: to half a surface cell ``d`` moves the moment of a force ``f`` by ``d |f|``, taken as
#: ``d |r| / RESOLUTION_LEVER`` (docs/two-contacts.md: 1 m left a 0.5 s Panda push at 0.94 of
#: the one-contact limit on a noise-free log).
RESOLUTION_LEVER = 0.5


def resolution_noise(residual: np.ndarray, spacing: float) -> float:
    """The residual misfit in N m that a single push leaves at the surface's resolution:
    ``spacing / 2 / RESOLUTION_LEVER`` of the largest ``|r_j|`` of the detected samples
    ``residual (m, nv)`` (0 when none). :func:`localize_two_contacts` takes it as the noise of every
    joint when the noise of each is below it (a noise-free log)."""
    if not len(residual):
        return 0.0
    return 0.5 * float(spacing) / RESOLUTION_LEVER * float(np.max(np.abs(residual)))


def _write_single(out: Localization, search: _TwoSearch, a: int, b: int,
                  g: _Grower, slot: int, point: int | None = None,
                  fit: tuple[float, bool] | None = None) -> None:
    """One contact on ``a:b`` at the grower's best point (refined to its cell), or at
    ``point`` (the pair's estimate of the same contact, from all the event's evidence), in
    ``slot``, with the pair's uncertainty and flag (``fit``)."""
    S, sc = search.S, search.scorer
    assert out.n_contacts is not None                # a two-contact result
    best = search.refined_misfit(g.top(), a, b)[0] if point is None else int(point)
    li = int(S.link[best])
    if fit is None:
        idx, acc = g.evidence()
        unc, alts = search.evidence(best, idx, acc, a, b)
        amb = unc > search.ambiguity_radius or len(alts) > 0
    else:
        unc, amb = fit
    for k in range(a, b):
        f, c, p = sc.single(np.array([best]), sc.at(search.Q[k]), search.R[k])
        out.link[k, slot] = li
        out.point_link[k, slot] = sc.core.link_points[best]
        out.point_world[k, slot] = p[0]
        out.force[k, slot] = f[0]
        out.cost[k] = c[0]
        out.uncertainty[k, slot] = unc
        out.ambiguous[k, slot] = amb
        out.n_contacts[k] = 1


def _write_pair(out: Localization, search: _TwoSearch, a: int, b: int, fit: _Fit
                ) -> None:
    S, sc = search.S, search.scorer
    assert out.n_contacts is not None                # a two-contact result
    i1, i2 = fit.idx
    terms = [[sc.terms(np.array([i]), sc.at(search.Q[k])) for i in (i1, i2)]
             for k in range(a, b)]                   # per sample: (A, D, world point) each
    A1, D1, p1 = (np.concatenate([t[0][j] for t in terms]) for j in range(3))
    A2, D2, p2 = (np.concatenate([t[1][j] for t in terms]) for j in range(3))
    f1, f2, c = pair_lsq(A1, D1, A2, D2, search.R[a:b] / sc.sigma)   # all samples at once
    for s, (i, f, p) in enumerate(((i1, f1, p1), (i2, f2, p2))):
        out.link[a:b, s] = int(S.link[i])
        out.point_link[a:b, s] = sc.core.link_points[i]
        out.point_world[a:b, s] = p
        out.force[a:b, s] = f
        out.uncertainty[a:b, s] = fit.spread[s]
        out.ambiguous[a:b, s] = fit.ambiguous[s]
    out.cost[a:b] = c
    out.n_contacts[a:b] = 2


def _smooth(out: Localization, n_win: int) -> None:
    """Zero-phase moving average of each slot's force over its runs of one link."""
    if n_win <= 1:
        return
    for s in (0, 1):
        lk = out.link[:, s]
        change = np.flatnonzero(np.diff(lk) != 0) + 1
        for a, b in zip(np.r_[0, change], np.r_[change, len(lk)], strict=True):
            if lk[a] >= 0:
                out.force[a:b, s] = moving_average(out.force[a:b, s], n_win)
