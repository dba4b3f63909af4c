"""Where on the arm, and how hard: a contact particle filter on the momentum residual.

A single point force ``f`` (world axes) at a point ``p`` of a link gives the joint torque
``tau_ext = J_p(q)^T f`` with the point's linear Jacobian ``J_p = J_lin - [p - o]x J_ang`` (the
link's parent joint ``o``, Pinocchio ``LOCAL_WORLD_ALIGNED`` joint Jacobian). The residual ``r``
of the momentum observer estimates ``tau_ext``. For each candidate point on the collision surface
(:mod:`.surface`) the best push through it is the small constrained least squares

    min_f  || S^-1 (J_p^T f - r) ||^2   with  f in the friction cone about the inward normal,

(``S``: the residual's noise per joint), the cone a polyhedron of ``m`` edges ``d_k`` (``f = sum
lambda_k d_k, lambda >= 0``). :func:`cone_lsq` solves it for many points at once and exactly: the
optimum of this convex problem is the unconstrained one, or the optimum on one facet
``{d_k, d_k+1}``, or on one edge, or zero; the least cost feasible candidate is the answer (the
tests check it against ``scipy.optimize.nnls`` on the same cone).

The particle filter (after Manuelli & Tedrake, IROS 2016) keeps ``n_particles`` surface points.
At the onset of a contact it scores a coarse sample of the candidate links' surfaces and keeps
the best; at every sample each particle may move to a neighbouring surface point, its log weight
gains ``-cost / (2 n_corr)`` (``n_corr`` samples of the residual are correlated through the
observer's filter, ``n_corr = 1 / (K h)``), and the set is resampled when its effective size
falls below half. The estimate is the link with the largest weight and the weighted mean of its
particles, put back on the surface; the force is re-solved there. Its uncertainty is the
weighted RMS distance of the particles to it.

What cannot be told apart is said, not guessed (``ambiguous``): a link moved by fewer than four
joints, or a residual that stands out of its noise on fewer than four joints from the base (a
force and a point have more unknowns than the residual has equations); surface points
on the line of action of the estimated force into which that force also pushes, when their best
push explains the residual within ``ambiguity_cost`` of the estimate's (``alternatives``: on one
link they give the same torques exactly); a spread of the particles over more than
``ambiguity_radius``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from forceobs.errors import InvalidParameter
from forceobs.observers.contact.surface import DEFAULT_SPACING, Surface, surface_from_robot
from forceobs.observers.momentum import MomentumObserver

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from forceobs.io.log import JointLog
    from forceobs.model.robot import Robot
    from forceobs.observers.contact.detect import Uncertainty
    from forceobs.observers.contact.online import ContactDetector
    from forceobs.observers.momentum import FrictionSpec

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


# ---------------------------------------------------------------------- the cone least squares
def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (numpy.cross without its axis bookkeeping)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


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
    # a tangent basis per normal
    a = np.where((np.abs(n[:, 0]) < 0.9)[:, None], [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    t1 = np.cross(n, a)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(-n, t1)
    th = 2 * np.pi * np.arange(m) / m
    D = (-n[:, None, :] + mu * (np.cos(th)[None, :, None] * t1[:, None, :]
                                + np.sin(th)[None, :, None] * t2[:, None, :]))
    return D / math.sqrt(1.0 + mu * mu)


def cone_lsq(H: np.ndarray, b: np.ndarray, c0: np.ndarray | float, D: np.ndarray,
             facet_normals: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``min_f f^T H f - 2 b^T f + c0`` over ``f = D^T lambda, lambda >= 0``, for many problems.

    Args:
        H: (P, 3, 3) symmetric positive semi-definite.
        b: (P, 3).
        c0: Constant term, scalar or (P,).
        D: Cone edges (P, m, 3), ordered around the axis (adjacent edges span the facets).
        facet_normals: ``d_k x d_k+1`` (P, m, 3) when known (they turn with the edges).

    Returns:
        ``f`` (P, 3) and the minimum cost (P,) (>= 0 when the cost is a sum of squares).
    """
    P, m, _ = D.shape
    c0 = np.broadcast_to(np.asarray(c0, float), (P,))
    # interior: the unconstrained optimum, which is the answer wherever it lies in the cone
    tr = np.trace(H, axis1=1, axis2=2)
    f = np.linalg.solve(H + (1e-12 * tr + 1e-300)[:, None, None] * np.eye(3),
                        b[..., None])[..., 0]
    cost = c0 - np.sum(b * f, axis=1)
    k0 = np.arange(m)
    k1 = (k0 + 1) % m
    facet_n = _cross(D[:, k0], D[:, k1]) if facet_normals is None else facet_normals
    out = np.flatnonzero(((facet_n @ f[:, :, None])[..., 0] < 0).any(axis=1))   # inward normals
    if len(out):
        f[out], cost[out] = _cone_boundary(H[out], b[out], c0[out], D[out])
    return f, np.maximum(cost, 0.0)


def _cone_boundary(H: np.ndarray, b: np.ndarray, c0: np.ndarray, D: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """The best of the cone's edges, facets and apex (the optimum when the unconstrained one
    is outside the cone)."""
    P, m, _ = D.shape
    G = (D @ H) @ D.transpose(0, 2, 1)                    # (P, m, m)
    g = (D @ b[:, :, None])[..., 0]                       # (P, m)
    best_cost = c0.copy()                                 # the apex, f = 0
    best_lam = np.zeros((P, m))
    rows = np.arange(P)
    # edges: lambda_k = max(0, g_k / G_kk), cost c0 - 2 s g + s^2 G = c0 - s g
    Gd = np.diagonal(G, axis1=1, axis2=2)
    s = np.where(Gd > 1e-300, np.maximum(g, 0.0) / np.maximum(Gd, 1e-300), 0.0)
    cost = c0[:, None] - s * g
    k = np.argmin(cost, axis=1)
    ck = cost[rows, k]
    better = ck < best_cost
    best_cost = np.where(better, ck, best_cost)
    best_lam[better, k[better]] = s[better, k[better]]
    # facets {k, k+1}: a 2x2 least squares, kept where both multipliers are >= 0
    k0 = np.arange(m)
    k1 = (k0 + 1) % m
    a11, a22, a12 = Gd, Gd[:, k1], G[:, k0, k1]
    g1, g2 = g, g[:, k1]
    det = a11 * a22 - a12 * a12
    ok = det > 1e-12 * (a11 * a22 + 1e-300)
    safe = np.where(ok, det, 1.0)
    l1 = (a22 * g1 - a12 * g2) / safe
    l2 = (a11 * g2 - a12 * g1) / safe
    feas = ok & (l1 >= 0) & (l2 >= 0)
    cost = np.where(feas, c0[:, None] - (l1 * g1 + l2 * g2), np.inf)
    k = np.argmin(cost, axis=1)
    ck = cost[rows, k]
    better = np.flatnonzero(ck < best_cost)
    if len(better):
        kb = k[better]
        best_lam[better] = 0.0
        best_lam[better, k0[kb]] = l1[better, kb]
        best_lam[better, k1[kb]] = l2[better, kb]
        best_cost[better] = ck[better]
    return (best_lam[:, None, :] @ D)[:, 0], best_cost


# ---------------------------------------------------------------------- results
@dataclass
class ContactEstimate:
    """The localizer's answer at one sample.

    Attributes:
        detected: A contact is detected.
        link: Index into :attr:`Surface.names` of the estimated link, or -1.
        link_name: Its name, or ``""``.
        point_link: Estimated point in m in the link's frame (NaN when not detected).
        point_world: The same point in world coordinates.
        force: Estimated force in N, world axes (zero when not detected).
        uncertainty: Weighted RMS distance in m of the particles to the estimate (NaN when not
            detected); on a link moved by fewer than four joints at least the link's RMS radius.
        ambiguous: The contact cannot be told apart from other surface points (see module doc).
        alternatives: World points that explain the residual as well (line of action), (n, 3).
        cost: Normalised squared residual misfit at the estimate.
    """

    detected: bool = False
    link: int = -1
    link_name: str = ""
    point_link: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    point_world: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    force: np.ndarray = field(default_factory=lambda: np.zeros(3))
    uncertainty: float = math.nan
    ambiguous: bool = False
    alternatives: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    cost: float = math.nan


@dataclass
class Localization:
    """The localizer over a log (one row per sample).

    Attributes:
        t: Time in s (N,).
        detected: (N,) bool.
        link: (N,) link index into ``links`` or -1.
        links: Link names.
        point_link: (N, 3) m in the link frame (NaN when not detected).
        point_world: (N, 3) m, world.
        force: (N, 3) N, world axes.
        uncertainty: (N,) m.
        ambiguous: (N,) bool.
        cost: (N,) normalised misfit.
        residual: (N, nv) the residual used, N m.
        particles: (N, n_particles, 3) world positions of the particles when recorded, else None.
        settings: How it was made.
    """

    t: np.ndarray
    detected: np.ndarray
    link: np.ndarray
    links: list[str]
    point_link: np.ndarray
    point_world: np.ndarray
    force: np.ndarray
    uncertainty: np.ndarray
    ambiguous: np.ndarray
    cost: np.ndarray
    residual: np.ndarray
    particles: np.ndarray | None = None
    settings: dict[str, Any] = field(default_factory=dict)

    def link_names(self) -> list[str]:
        """Per-sample link name (``""`` when none)."""
        return [self.links[i] if i >= 0 else "" for i in self.link]


# ---------------------------------------------------------------------- the filter
def _check_positive(name: str, value: Any, hint: str) -> float:
    if not (isinstance(value, (int, float, np.floating)) and math.isfinite(value) and value > 0):
        raise InvalidParameter(name, value, hint)
    return float(value)


class ContactLocalizer:
    """Streaming single-contact localizer: :meth:`update` ``(t, q, v, tau)`` like the observer,
    or :meth:`step` ``(q, residual)`` when the residual comes from elsewhere.

    Args:
        robot: The observer's model.
        links: Candidate links (default: every link with collision geometry).
        surface: A sampled :class:`Surface` (default: sampled from the URDF at ``spacing``).
        spacing: Surface sampling in m.
        mu: Friction coefficient of the cone (pushes only: the force points into the surface).
        n_facets: Edges of the polyhedral cone.
        n_particles: Particles kept.
        noise_std: Residual noise per joint in N m (scalar or (nv,)); the cost is normalised by
            it. ``None``: estimated from the residual while no contact is detected.
        threshold: Detection by :meth:`step` when no flag is given and no ``detector``:
            ``max_j |r_j| > threshold`` (N m; scalar or (nv,)).
        gain, friction, method, torque_hold: The momentum observer of :meth:`update`.
        n_corr: Residual samples per independent measurement (default ``1 / (K h)``, at least 1).
        ambiguity_radius: Particle spread in m above which the contact is called ambiguous.
        ambiguity_cost: Cost margin under which a point on the line of action is as good.
        refine: Score each surface sample by the best point of its cell (a linearised shift
            along the surface of at most 0.6 ``spacing``), and report that point.
        detector: A :class:`~forceobs.observers.contact.online.ContactDetector` (same gain and
            friction) whose uncertainty-aware alarm, isolation and noise :meth:`update` uses
            instead of the constant ``threshold`` (it runs its own observer).
        seed: Seed of the particle moves and resampling.
    """

    def __init__(self, robot: Robot, links: list[str] | None = None, *,  # noqa: PLR0913
                 surface: Surface | None = None, spacing: float = DEFAULT_SPACING,
                 mu: float = 0.5, n_facets: int = 8, n_particles: int = 100,
                 noise_std: ArrayLike | None = None, threshold: ArrayLike = 2.0,
                 gain: float | np.ndarray = 200.0,
                 friction: FrictionSpec = "robot", method: str = "exact", torque_hold: str = "zoh",
                 n_corr: float | None = None, ambiguity_radius: float = 0.02,
                 ambiguity_cost: float = 4.0, n_init: int = 2000, memory: float | None = 1.0,
                 grid_chunk: int = 40, refine: bool = True,
                 detector: ContactDetector | None = None,
                 seed: int = 0) -> None:
        self.robot = robot
        self.model = robot.model
        self.data = self.model.createData()
        nv = robot.nv
        self.mu = _check_positive("mu", mu, "friction coefficient must be > 0 (e.g. 0.5)")
        if not (isinstance(n_facets, (int, np.integer)) and n_facets >= 3):
            raise InvalidParameter("n_facets", n_facets, "the cone needs >= 3 edges")
        if not (isinstance(n_particles, (int, np.integer)) and n_particles >= 4):
            raise InvalidParameter("n_particles", n_particles, "use at least 4 particles")
        self.n_particles = int(n_particles)
        self.memory = None if memory is None else _check_positive(
            "memory", memory, "the evidence time constant in s must be > 0 (or None)")
        if not (isinstance(grid_chunk, (int, np.integer)) and grid_chunk >= 1):
            raise InvalidParameter("grid_chunk", grid_chunk, "grid points per step, >= 1")
        self.grid_chunk = int(grid_chunk)
        self.n_explore = max(2, self.n_particles // 20)
        self.ambiguity_radius = _check_positive("ambiguity_radius", ambiguity_radius,
                                                "a distance > 0 m, e.g. 0.02")
        self.ambiguity_cost = _check_positive("ambiguity_cost", ambiguity_cost,
                                              "a cost margin > 0, e.g. 4")
        self.threshold = self._per_joint("threshold", threshold, nv)
        self.noise_std = None if noise_std is None else self._per_joint("noise_std",
                                                                        noise_std, nv)
        self.n_corr = None if n_corr is None else _check_positive("n_corr", n_corr, "> 0")
        self.surface = surface if surface is not None else surface_from_robot(
            robot, links, spacing=spacing, seed=seed)
        S = self.surface
        self.names = S.names
        # each candidate link's joint, in a compact index over the joints used
        self._joint_ids = np.unique(S.joints)
        self._jslot = np.searchsorted(self._joint_ids, S.joints)     # per link -> joint slot
        self._pslot = self._jslot[S.link]                             # per point
        self._D = cone_generators(S.normals, self.mu, int(n_facets))   # joint frame
        k1 = (np.arange(int(n_facets)) + 1) % int(n_facets)
        self._facets = _cross(self._D, self._D[:, k1])                    # their facet normals
        # tangent basis per point (joint frame) and the half-size of a sample's cell
        t1 = np.cross(S.normals, np.where((np.abs(S.normals[:, 0]) < 0.9)[:, None],
                                          [[1.0, 0, 0]], [[0, 1.0, 0]]))
        t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
        self._tangent = np.stack([t1, np.cross(S.normals, t1)], axis=2)   # (S, 3, 2)
        self.cell = 0.6 * S.spacing if refine else 0.0
        self._neighbours = self._neighbour_table(S, k=8)
        self._rng = np.random.default_rng(seed)
        n_init = max(self.n_particles, int(n_init))
        self._coarse = (np.arange(len(S)) if len(S) <= n_init else
                        np.sort(self._rng.choice(len(S), n_init, replace=False)))
        from scipy.spatial import cKDTree

        self._tree = [cKDTree(S.points[S.link == li]) for li in range(len(S.names))]
        self._index = [np.flatnonzero(S.link == li) for li in range(len(S.names))]
        self._link_pts = S.in_link_frame(self.model, np.arange(len(S)))
        # joints that move each link: with fewer than 4 the residual's equations cannot fix the
        # three force components and a point on the surface (always ambiguous)
        self._moving = np.array([self.model.joints[int(j)].idx_v + self.model.joints[int(j)].nv
                                 for j in S.joints])
        self._extent = np.array([np.sqrt(np.mean(np.sum((S.points[S.link == li]
                                                         - S.points[S.link == li].mean(0)) ** 2,
                                                        axis=1)))
                                 for li in range(len(S.names))])
        self.ambiguity_every = 25
        self.detector = detector
        self.observer = MomentumObserver(robot, gain=gain, friction=friction, method=method,
                                         torque_hold=torque_hold)
        self._gain = float(np.min(np.atleast_1d(gain)))
        self.reset()

    # ------------------------------------------------------------------ set-up
    @staticmethod
    def _per_joint(name: str, value: Any, nv: int) -> np.ndarray:
        a = np.asarray(value, float)
        a = np.full(nv, float(a)) if a.ndim == 0 else a
        if a.shape != (nv,) or not np.isfinite(a).all() or (a <= 0).any():
            raise InvalidParameter(name, value, f"give one value > 0 or {nv} values > 0 (N m)")
        return a

    @staticmethod
    def _neighbour_table(S: Surface, k: int) -> np.ndarray:
        """Indices of the ``k`` nearest points of the same link, shape (S, k)."""
        from scipy.spatial import cKDTree

        shifted = S.points + (S.link * 1e3)[:, None] * np.array([1.0, 0.0, 0.0])
        k = min(k, len(S) - 1) if len(S) > 1 else 1
        _, idx = cKDTree(shifted).query(shifted, k=k + 1)
        return np.atleast_2d(idx)[:, 1:] if k >= 1 else idx[:, None]

    def reset(self) -> None:
        """Forget everything: the observer restarts and the particles are dropped."""
        self.observer.reset()
        if self.detector is not None:
            self.detector.reset()
        self.particles: np.ndarray | None = None
        self.acc: np.ndarray | None = None
        self._var = np.zeros(self.robot.nv)
        self._nvar = 0
        self._t_prev: float | None = None
        self._h: float | None = None
        self.last = ContactEstimate()

    # ------------------------------------------------------------------ core
    def _kinematics(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                  np.ndarray]:
        """Per used joint: rotation (J,3,3), origin (J,3), linear and angular Jacobians."""
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q)
        ids = self._joint_ids
        R = np.empty((len(ids), 3, 3))
        o = np.empty((len(ids), 3))
        J = np.empty((len(ids), 6, model.nv))
        for s, j in enumerate(ids):
            M = data.oMi[int(j)]
            R[s], o[s] = M.rotation, M.translation
            J[s] = pin.getJointJacobian(model, data, int(j), LWA)
        return R, o, J[:, :3], J[:, 3:]

    def _scores(self, idx: np.ndarray, kin: tuple, r: np.ndarray, sigma: np.ndarray,
                at: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Best push force (P, 3), normalised cost (P,) and world positions (P, 3) of points
        ``idx`` (or of the world points ``at`` with the links and normals of ``idx``)."""
        R, o, JL, JA = kin
        slot = self._pslot[idx]
        Rp = R[slot]
        if at is None:
            d = (Rp @ self.surface.points[idx][:, :, None])[..., 0]  # offset from the joint
        else:
            d = at - o[slot]
        # J_p = JL - [d]x JA, weighted by 1/sigma (columns): row i of [d]x JA is d x (JA col)
        Jl, Ja = (JL / sigma)[slot], (JA / sigma)[slot]                # (P, 3, nv)
        d0, d1, d2 = d[:, 0, None], d[:, 1, None], d[:, 2, None]
        A = np.stack([Jl[:, 0] - (d1 * Ja[:, 2] - d2 * Ja[:, 1]),
                      Jl[:, 1] - (d2 * Ja[:, 0] - d0 * Ja[:, 2]),
                      Jl[:, 2] - (d0 * Ja[:, 1] - d1 * Ja[:, 0])], axis=1)
        rw = r / sigma
        H = A @ A.transpose(0, 2, 1)
        b = A @ rw
        RpT = Rp.transpose(0, 2, 1)
        D = self._D[idx] @ RpT                                        # cone edges, world
        f, cost = cone_lsq(H, b, float(rw @ rw), D, self._facets[idx] @ RpT)
        pos = d + o[slot]
        if at is not None or self.cell == 0:
            return f, cost, pos
        # each sample stands for its cell: the best tangent shift |delta| <= cell with the
        # force held (linearised: d tau = -J_ang^T [f]x T delta), and the cost there
        Tw = Rp @ self._tangent[idx]                                  # (P, 3, 2)
        e = rw - (f[:, None, :] @ A)[:, 0]                            # (P, nv)
        fxT = _cross(f[:, None, :], Tw.transpose(0, 2, 1))            # (P, 2, 3)
        G = -(fxT @ Ja)                                               # (P, 2, nv) = G^T
        H2 = G @ G.transpose(0, 2, 1)
        b2 = (G @ e[:, :, None])[..., 0]
        tr = H2[:, 0, 0] + H2[:, 1, 1]
        delta = np.linalg.solve(H2 + (1e-9 * tr + 1e-300)[:, None, None] * np.eye(2),
                                b2[..., None])[..., 0]
        n = np.sqrt(np.sum(delta * delta, axis=1))
        delta *= np.minimum(1.0, self.cell / np.maximum(n, 1e-300))[:, None]
        cost = cost - 2.0 * np.sum(delta * b2, axis=1) + np.einsum("pi,pij,pj->p", delta, H2,
                                                                     delta)
        return f, np.maximum(cost, 0.0), pos + (Tw @ delta[:, :, None])[..., 0]

    def _sigma(self) -> np.ndarray:
        if self.noise_std is not None:
            return self.noise_std
        if self._nvar < 20:
            floor = 0.05 * self.threshold
            return np.maximum(np.sqrt(self._var) if self._nvar else floor, floor)
        return np.maximum(np.sqrt(self._var), 1e-3 * self.threshold)

    def update(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
               detected: bool | None = None, candidates: list[int] | None = None
               ) -> ContactEstimate:
        """Feed one sample of the joint log; returns the :class:`ContactEstimate` at ``t``.

        With a ``detector`` (:class:`~forceobs.observers.contact.online.ContactDetector`) its
        residual, alarm and isolated link are used: the search starts on that link and the
        deeper ones (a push through the deeper joints' axes loads only up to it).
        """
        if self.detector is not None:
            st = self.detector.update(t, q, v, tau)
            r = st.residual
            if detected is None:
                detected = bool(st.detected)
            if candidates is None and st.link > 0:
                candidates = [li for li, j in enumerate(self.surface.joints) if j >= st.link]
            if self.noise_std is None:
                self.noise_std = np.maximum(np.asarray(self.detector.sigma, float), 1e-6)
        else:
            r = self.observer.update(t, q, v, tau)
        if self._t_prev is not None:
            self._h = float(t) - self._t_prev
        self._t_prev = float(t)
        return self.step(np.asarray(q, float), r, detected=detected, candidates=candidates)

    def step(self, q: np.ndarray, residual: np.ndarray, detected: bool | None = None,
             candidates: list[int] | None = None, h: float | None = None) -> ContactEstimate:
        """One localization step from a residual ``(nv,)`` N m at configuration ``q``.

        Args:
            detected: Contact detected at this sample (default ``max |r| > threshold``).
            candidates: Link indices allowed (e.g. from an isolation), default all.
            h: Sample interval in s (for the residual's correlation), default the last seen.
        """
        r = np.asarray(residual, float)
        if detected is None:
            detected = bool((np.abs(r) > self.threshold).any())
        if h is not None:
            self._h = float(h)
        if not detected:
            if self.noise_std is None:        # running noise estimate on contact-free samples
                self._nvar += 1
                a = 1.0 / min(self._nvar, 2000)
                self._var += a * (r * r - self._var)
            self.particles = None
            self.last = ContactEstimate()
            return self.last
        sigma = self._sigma()
        kin = self._kinematics(q)
        S = self.surface
        nc = self._ncorr()
        P = self.n_particles
        rng = self._rng
        if self.particles is None:            # onset: score the whole coarse grid once
            pool = self._coarse
            if candidates is not None:
                allowed = np.isin(S.link[pool], np.asarray(candidates, int))
                pool = pool[allowed] if allowed.any() else pool
            self._pool = pool
            f_all, cost, pw_all = self._scores(pool, kin, r, sigma)
            self._grid_acc = cost.copy()
            self._rr = 0
            pick = rng.choice(len(pool), P, p=_softmin(cost, nc))
            self.particles, self.acc = pool[pick], cost[pick]
            f, cost, pw = f_all[pick], cost[pick], pw_all[pick]
        else:
            decay = math.exp(-(self._h or 0.0) / self.memory) if self.memory else 1.0
            pool = self._pool
            assert self.acc is not None           # set with the particles at the onset
            parts, acc = self.particles.copy(), self.acc.copy()
            # resampling on the evidence so far: particles of negligible weight, and always the
            # worst few (explorers), are replaced, half by copies of good particles, half by
            # grid points drawn from the grid's accumulated evidence; a grid point enters as
            # good as the best particle plus its deficit on the grid (its evidence is coarse:
            # it must get the chance to settle)
            w = _softmin(acc, nc)
            bad = np.union1d(np.flatnonzero(w < 1e-3 / P),
                             np.argsort(acc)[-self.n_explore:])
            nb = len(bad)
            half = max(nb // 2, min(nb, self.n_explore))
            src = rng.choice(P, nb - half, p=w)
            ga = self._grid_acc
            g = rng.choice(len(pool), half, p=_softmin(ga, nc))
            parts[bad] = np.concatenate([parts[src], pool[g]])
            acc[bad] = np.concatenate([acc[src], acc.min() + (ga[g] - ga.min())])
            # a step to a neighbouring surface point
            move = rng.random(P) < 0.5
            parts[move] = self._neighbours[parts[move],
                                           rng.integers(0, self._neighbours.shape[1],
                                                        int(move.sum()))]
            m = min(self.grid_chunk, len(pool))
            chunk = (self._rr + np.arange(m)) % len(pool)
            self._rr = int((self._rr + m) % len(pool))
            f, cost, pw = self._scores(np.concatenate([parts, pool[chunk]]), kin, r, sigma)
            ga *= decay
            ga[chunk] += cost[P:] * (len(pool) / m)
            f, cost, pw = f[:P], cost[:P], pw[:P]
            self.particles, self.acc = parts, acc * decay + cost
        w = _softmin(self.acc, nc)
        self.last = self._estimate(w, pw, f, cost, kin, r, sigma)
        self._pw = pw
        return self.last

    def _ncorr(self) -> float:
        if self.n_corr is not None:
            return self.n_corr
        if self._h is None:
            return 1.0
        return max(1.0, 1.0 / (self._gain * self._h))

    def _estimate(self, w: np.ndarray, pw: np.ndarray, f: np.ndarray, cost: np.ndarray,
                  kin: tuple, r: np.ndarray, sigma: np.ndarray) -> ContactEstimate:
        """The link with the largest weight, its particle nearest the weighted mean."""
        S = self.surface
        assert self.particles is not None         # called by step() after the particles moved
        links = S.link[self.particles]
        lw = np.bincount(links, weights=w, minlength=len(S.names))
        li = int(np.argmax(lw))
        sel = np.flatnonzero(links == li)
        wl = w[sel] / w[sel].sum()
        mean = wl @ pw[sel]
        i = int(sel[np.argmin(np.sum((pw[sel] - mean) ** 2, axis=1))])
        p, fi, ci = pw[i], f[i], float(cost[i])
        spread = float(np.sqrt(w @ np.sum((pw - p) ** 2, axis=1)))
        self._since_alt = getattr(self, "_since_alt", 0) + 1
        if self.last.link != li or self._since_alt >= self.ambiguity_every:
            self._alts = self._alternatives(fi, p, ci, kin, r, sigma)
            self._since_alt = 0
        alts = self._alts
        few = min(self._moving[li], _loaded_joints(r, sigma)) < 4
        ambiguous = spread > self.ambiguity_radius or len(alts) > 0 or few
        if few:                        # anywhere on the link: its RMS radius, not the particles'
            spread = max(spread, float(self._extent[li]))
        best = int(self.particles[i])
        return ContactEstimate(True, li, S.names[li], self._link_pts[best].copy(), p.copy(),
                               fi.copy(), spread, ambiguous, alts, ci)

    def _alternatives(self, f: np.ndarray, p: np.ndarray, cost: float, kin: tuple,
                      r: np.ndarray, sigma: np.ndarray) -> np.ndarray:
        """Surface points on the line of action of ``f`` through ``p`` (more than
        ``ambiguity_radius`` away, within the sampling) into which ``f`` also pushes and whose
        best push explains the residual within ``ambiguity_cost``."""
        fn = float(np.linalg.norm(f))
        if fn < 1e-9:
            return np.zeros((0, 3))
        u = f / fn
        R, o = kin[0], kin[1]
        S = self.surface
        slot = self._pslot
        # the line in each joint's frame (no per-point rotation of the whole surface)
        p_j = np.einsum("sji,sj->si", R, p - o)[slot]
        u_j = np.einsum("sji,j->si", R, u)[slot]
        rel = S.points - p_j
        along = np.sum(rel * u_j, axis=1)
        off2 = np.sum(rel * rel, axis=1) - along * along
        near = ((off2 < (1.5 * S.spacing) ** 2) & (np.abs(along) > self.ambiguity_radius)
                & (np.sum(S.normals * u_j, axis=1) < 0))
        if not near.any():
            return np.zeros((0, 3))
        cand = np.flatnonzero(near)
        # each candidate moved onto the line (the surface crosses it within the sampling)
        on_line = p + along[cand, None] * u
        _, c, pc = self._scores(cand, kin, r, sigma, at=on_line)
        good = c <= cost + self.ambiguity_cost
        if not good.any():
            return np.zeros((0, 3))
        # one representative per cluster (within ambiguity_radius)
        out: list[np.ndarray] = []
        for x in pc[good][np.argsort(c[good])]:
            if all(np.linalg.norm(x - y) > self.ambiguity_radius for y in out):
                out.append(x)
        return np.array(out)

    def event_point(self, Q: np.ndarray, Rr: np.ndarray, seeds: np.ndarray, sigma: np.ndarray,
                    radius: float = 0.03, stride: int = 5) -> tuple[np.ndarray, np.ndarray]:
        """Surface points near ``seeds`` (within ``radius`` on the same link) and their misfit
        summed over a whole event (samples ``Q (n, nq)``, residuals ``Rr (n, nv)``; every
        ``stride``-th sample, scaled back): the batch search for a contact that stays put."""
        S = self.surface
        cand: set[int] = set()
        for i in np.unique(seeds):
            li = int(S.link[i])
            near = self._tree[li].query_ball_point(S.points[i], radius)
            cand.update(int(x) for x in self._index[li][near])
        idx = np.array(sorted(cand))
        acc = np.zeros(len(idx))
        ks = range(0, len(Q), max(1, int(stride)))
        for k in ks:
            _, c, _ = self._scores(idx, self._kinematics(Q[k]), Rr[k], sigma)
            acc += c
        return idx, acc * (len(Q) / max(1, len(ks)))

    @property
    def particle_positions(self) -> np.ndarray:
        """World positions (P, 3) of the particles at the last step (empty when none)."""
        return getattr(self, "_pw", np.zeros((0, 3))) if self.particles is not None else \
            np.zeros((0, 3))


def _loaded_joints(r: np.ndarray, sigma: np.ndarray, n_sigma: float = 3.0) -> int:
    """Joints from the base up to the last one whose residual stands out of its noise: the
    residual equations that carry the contact (a push through the axes of the joints beyond
    its link loads only up to it, and a deeper point on that line explains it as well)."""
    loud = np.flatnonzero(np.abs(r) > n_sigma * sigma)
    return int(loud[-1]) + 1 if len(loud) else 0


def _softmin(cost: np.ndarray, n_corr: float) -> np.ndarray:
    """Normalised weights ``exp(-cost / (2 n_corr))``."""
    w = np.exp(-0.5 * (cost - cost.min()) / n_corr)
    return w / w.sum()


# ---------------------------------------------------------------------- batch
def localize(robot: Robot, log: JointLog, links: list[str] | None = None, *,  # noqa: PLR0913
             residual: np.ndarray | None = None,
             detected: np.ndarray | None = None, record_particles: bool = False,
             refine_events: bool = True, force_smoothing: float = 0.02,
             detection: str = "model", uncertainty: Uncertainty | None = None,
             progress: bool = False,
             **kw: Any) -> Localization:
    """Localize the contact at every sample of a log (the streaming filter run over it).

    Args:
        robot: The observer's model.
        log: The :class:`~forceobs.JointLog`.
        links: Candidate links (default every link with collision geometry).
        residual: The momentum residual (N, nv) (default: computed with ``gain``/``friction``).
        detected: Contact flags (N,); default from ``detection``.
        detection: ``"model"``: the uncertainty-aware thresholds of :mod:`.detect` (friction
            and mass bands, noise measured on the residual) and the isolation of
            :mod:`.isolate` (its candidate links bound the search, its noise weights the
            misfit); ``"constant"``: ``max_j |r_j| > threshold``.
        uncertainty: The :class:`~forceobs.observers.contact.detect.Uncertainty` bands of the
            ``"model"`` detection (default its defaults).
        record_particles: Keep the particles' world positions per sample (for the view).
        refine_events: Batch answer per event (a run of detected samples): the surface point
            with the least misfit summed over the whole event, searched within 3 cm of the
            filter's best particles at its end, then its force per sample. For a contact that
            stays at one point (a push); ``False`` keeps the filter's causal answer per sample.
        force_smoothing: With ``refine_events``: window in s of a zero-phase moving average of
            the event's force (0: none).
        progress: Progress bar on stderr (only on a terminal).
        **kw: :class:`ContactLocalizer` options (``gain``, ``friction``, ``mu``, ``noise_std``,
            ``threshold``, ``n_particles``, ``spacing``, ``seed``, ...).
    """
    from forceobs.observers import momentum_residual

    log.validate(robot)
    if detection not in ("model", "constant"):
        raise InvalidParameter("detection", detection, "use 'model' (uncertainty-aware "
                               "thresholds) or 'constant' (max |r| > threshold)")
    if not (isinstance(force_smoothing, (int, float)) and force_smoothing >= 0):
        raise InvalidParameter("force_smoothing", force_smoothing, "a window >= 0 s, e.g. 0.02")
    loc = ContactLocalizer(robot, links, **kw)
    if residual is None:
        residual = momentum_residual(robot, log, gain=kw.get("gain", 200.0),
                                     friction=kw.get("friction", "robot"),
                                     method=kw.get("method", "exact"),
                                     torque_hold=kw.get("torque_hold", "zoh"))
    residual = np.asarray(residual, float)
    n, nv = len(log.t), robot.nv
    if residual.shape != (n, nv):
        raise InvalidParameter("residual", residual.shape, f"needs shape ({n}, {nv})")
    iso = None
    if detected is None and detection == "model":
        from forceobs.observers.contact.detect import detect as _detect
        from forceobs.observers.contact.detect import thresholds as _thresholds
        from forceobs.observers.contact.isolate import isolate as _isolate

        th = _thresholds(robot, log, residual, gain=kw.get("gain", 200.0),
                         friction=kw.get("friction", "robot"), method=kw.get("method", "exact"),
                         torque_hold=kw.get("torque_hold", "zoh"), uncertainty=uncertainty)
        det = _detect(residual, th)
        detected = det.detected
        iso = _isolate(robot, log.q, residual, det)
        if loc.noise_std is None:
            loc.noise_std = np.maximum(np.asarray(th.sigma, float), 1e-6)
    elif detected is None:
        detected = (np.abs(residual) > loc.threshold).any(axis=1)
    detected = np.asarray(detected, bool)
    if detected.shape != (n,):
        raise InvalidParameter("detected", detected.shape, f"needs shape ({n},)")
    # per event: the links the isolation finds consistent (union over the event), as the
    # candidates of the search (the batch knows the whole event at its onset)
    cands: list[list[int] | None] = [None] * n
    if iso is not None:
        joints = loc.surface.joints
        k = 0
        while k < n:
            if not detected[k]:
                k += 1
                continue
            e = k
            while e < n and detected[e]:
                e += 1
            allowed = sorted({int(j) for kk in range(k, e) for j in iso.candidates(kk)})
            event_links = [li for li, j in enumerate(joints) if j in allowed]
            for kk in range(k, e):
                cands[kk] = event_links or None
            k = e
    out = Localization(log.t.copy(), detected.copy(), np.full(n, -1), list(loc.names),
                       np.full((n, 3), np.nan), np.full((n, 3), np.nan), np.zeros((n, 3)),
                       np.full(n, np.nan), np.zeros(n, bool), np.full(n, np.nan), residual,
                       np.full((n, loc.n_particles, 3), np.nan) if record_particles else None)
    h = np.diff(log.t)
    it = range(n)
    if progress:
        import sys

        from tqdm import tqdm

        it = tqdm(it, file=sys.stderr, unit="sample", desc="localize", mininterval=0.5,
                  disable=not sys.stderr.isatty())
    events: list[tuple[int, int, np.ndarray, np.ndarray]] = []   # start, stop, seeds, sigma
    start = None
    for k in it:
        est = loc.step(log.q[k], residual[k], detected=bool(detected[k]), candidates=cands[k],
                       h=float(h[k - 1]) if k else (float(h[0]) if len(h) else None))
        if not est.detected:
            continue
        if start is None or not detected[k - 1]:
            start = k
        if k == n - 1 or not detected[k + 1]:
            # seeds: the particles, best first, then the grid's best (other regions the
            # evidence supports as well must enter the event's search and its spread)
            assert loc.particles is not None and loc.acc is not None   # est.detected
            order = np.argsort(loc.acc)
            grid = loc._pool[np.argsort(loc._grid_acc)[:40]]
            events.append((start, k + 1, np.concatenate([loc.particles[order], grid]),
                           loc._sigma().copy()))
        out.link[k] = est.link
        out.point_link[k], out.point_world[k], out.force[k] = (est.point_link, est.point_world,
                                                               est.force)
        out.uncertainty[k], out.ambiguous[k], out.cost[k] = (est.uncertainty, est.ambiguous,
                                                             est.cost)
        if out.particles is not None:          # record_particles
            out.particles[k] = loc.particle_positions
    if refine_events:
        for a, b, seeds, sigma in events:
            _refine_event(loc, log, residual, out, a, b, seeds, sigma, force_smoothing)
    out.settings = {"links": list(loc.names), "mu": loc.mu, "n_particles": loc.n_particles,
                    "refine_events": bool(refine_events), "detection": detection,
                    "spacing": loc.surface.spacing, "threshold": loc.threshold.tolist(),
                    "noise_std": None if loc.noise_std is None else loc.noise_std.tolist(),
                    "ambiguity_radius": loc.ambiguity_radius}
    return out


def _refine_event(loc: ContactLocalizer, log: JointLog, residual: np.ndarray, out: Localization,  # noqa: PLR0913
                  a: int, b: int, seeds: np.ndarray, sigma: np.ndarray,
                  force_smoothing: float) -> None:
    """Batch answer for one event (samples ``a:b``): the surface point with the least misfit
    summed over the event, searched around the filter's best particles; per sample its force
    (and cell shift); the uncertainty from the event's evidence around it."""
    S = loc.surface
    if b - a < 5:
        return
    # a handful of distinct seeds, best first
    picked: list[int] = []
    n_part = loc.n_particles
    for n, i in enumerate(seeds):
        if len(picked) >= (8 if n < n_part else 16):
            if n < n_part:
                continue
            break
        if all(S.link[i] != S.link[j] or np.linalg.norm(S.points[i] - S.points[j]) > 0.02
               for j in picked):
            picked.append(int(i))
    Q, Rr = log.q[a:b], residual[a:b]
    idx, acc = loc.event_point(Q, Rr, np.array(picked), sigma)
    best = int(idx[np.argmin(acc)])
    h = float(np.median(np.diff(log.t[a:b]))) if b - a > 1 else 1e-3
    nc = loc.n_corr if loc.n_corr is not None else max(1.0, 1.0 / (loc._gain * h))
    w = _softmin(acc, nc)
    d = S.points[idx] - S.points[best]           # same joint frame within one link
    same = S.link[idx] == S.link[best]
    spread = float(np.sqrt(np.sum(w * np.where(same, np.sum(d * d, axis=1), 1.0))))
    li = int(S.link[best])
    few = min(loc._moving[li], _loaded_joints(np.mean(np.abs(Rr), axis=0), sigma)) < 4
    if few:
        spread = max(spread, float(loc._extent[li]))
    alts = np.zeros((0, 3))
    for j, k in enumerate(range(a, b)):
        kin = loc._kinematics(log.q[k])
        f, c, p = loc._scores(np.array([best]), kin, residual[k], sigma)
        if j % loc.ambiguity_every == 0:
            alts = loc._alternatives(f[0], p[0], float(c[0]), kin, residual[k], sigma)
        jMi = kin[0][loc._pslot[best]], kin[1][loc._pslot[best]]
        p_joint = jMi[0].T @ (p[0] - jMi[1])
        out.link[k] = li
        out.point_world[k], out.force[k], out.cost[k] = p[0], f[0], float(c[0])
        out.point_link[k] = S.in_link_frame(loc.model, np.array([best]), p_joint[None])[0]
        out.uncertainty[k] = spread
        out.ambiguous[k] = spread > loc.ambiguity_radius or len(alts) > 0 or few
    # zero-phase moving average of the force over force_smoothing s (batch: past and future)
    n_win = int(round(force_smoothing / h)) | 1
    if n_win > 1 and b - a > n_win:
        ker = np.ones(n_win)
        norm = np.convolve(np.ones(b - a), ker, mode="same")
        out.force[a:b] = np.column_stack([np.convolve(out.force[a:b, i], ker, mode="same")
                                          for i in range(3)]) / norm[:, None]
