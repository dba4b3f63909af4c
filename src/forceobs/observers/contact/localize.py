"""Where on the arm, and how hard: one point contact from the momentum residual.

A push ``f`` (N, world axes) at a surface point ``p`` (m) gives ``tau_ext = J_p(q)^T f``; per
candidate point the best push in its friction cone is a small least squares weighted by the
residual's uncertainty per joint (:func:`cone_lsq`, scored by :mod:`.core`). Online,
:class:`ContactLocalizer` is a particle filter over the surface (after Manuelli & Tedrake, IROS
2016); over a log, :func:`localize_contact` runs it (:func:`filter_log`), settles each event with
all its samples (:func:`settle_events`: search, refinement along the surface, the consistent set)
and finishes the result (:func:`finish_localization`). ``ambiguous`` says what the residual
cannot tell apart. docs/contact.md has the method, its evidence and the numbers."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from forceobs.checks import per_joint, positive
from forceobs.errors import InvalidParameter
from forceobs.model.spatial import cross, skew
from forceobs.observers.contact.core import (
    ContactSurface,
    Kinematics,
    coarse_sample,
)
from forceobs.observers.contact.isolate import joint_frame
from forceobs.observers.contact.kernel import (
    cone_lsq_many,
    greedy_representatives,
    points_near_line,
)
from forceobs.observers.contact.settings import LocalizerSettings, with_options
from forceobs.observers.contact.surface import Surface, surface_from_robot
from forceobs.observers.momentum import MomentumObserver

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from forceobs.io.log import JointLog
    from forceobs.model.robot import Robot
    from forceobs.observers.contact.detect import Uncertainty
    from forceobs.observers.contact.online import ContactDetector

# ---------------------------------------------------------------------- the cone least squares
def cone_lsq(H: np.ndarray, b: np.ndarray, c0: np.ndarray | float, D: np.ndarray,
             facet_normals: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``min_f f^T H f - 2 b^T f + c0`` over ``f = D^T lambda, lambda >= 0``, for many problems.

    Exact: the optimum of this convex problem is the unconstrained one where it lies in the
    cone, else the best of the facets ``{d_k, d_k+1}``, the edges and the apex ``f = 0``
    (compiled, :func:`.kernel.cone_lsq_many`). Where several edges or facets give the same
    cost to rounding (a point whose Jacobian reaches fewer than three directions) the one of
    least force is kept.

    Args:
        H: (P, 3, 3) symmetric positive semi-definite.
        b: (P, 3), in the range of ``H`` (normal equations ``A A^T f = A r``).
        c0: Constant term, scalar or (P,).
        D: Cone edges (P, m, 3), ordered around the axis (adjacent edges span the facets).
        facet_normals: ``d_k x d_k+1`` (P, m, 3) when known (they turn with the edges).

    Returns:
        ``f`` (P, 3) and the minimum cost (P,) (>= 0 when the cost is a sum of squares).
    """
    D = np.ascontiguousarray(D, float)
    H, b = np.asarray(H, float), np.asarray(b, float)
    if D.ndim != 3 or D.shape[2] != 3 or D.shape[1] < 3:
        raise InvalidParameter("D", D.shape, "cone edges of shape (P, m >= 3, 3)")
    P, m, _ = D.shape
    k1 = (np.arange(m) + 1) % m
    F = cross(D, D[:, k1]) if facet_normals is None else np.asarray(facet_normals, float)
    for name, a, want in (("H", H, (P, 3, 3)), ("b", b, (P, 3)), ("facet_normals", F, D.shape)):
        if a.shape != want:                  # the compiled loop reads them without checks
            raise InvalidParameter(name, a.shape, f"shape {want} to match the edges {D.shape}")
    return cone_lsq_many(np.ascontiguousarray(H, float), np.ascontiguousarray(b, float),
                         np.ascontiguousarray(np.broadcast_to(np.asarray(c0, float), (P,))), D,
                         np.ascontiguousarray(F, float))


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
        body: Index into :attr:`ContactLocalizer.bodies` of the rigid body touched (the links
            fixed to one joint move as one body: the residual cannot tell them apart), or -1.
        body_links: The names of that body's links (the estimated link is one of them).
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
    body: int = -1
    body_links: tuple[str, ...] = ()


@dataclass
class Localization:
    """Contacts over a log, one row per sample: of :func:`localize_contact` (one contact:
    per-contact arrays without a contacts axis) or of :func:`~.multi.localize_two_contacts` (a
    contacts axis of 2: slot 0 the contact that was there first, slot 1 the second).

    Attributes:
        t: Time in s (N,).
        detected: (N,) bool.
        link: (N,) or (N, C) link index into ``links``, -1 when none.
        links: Link names.
        point_link: (N, 3) or (N, C, 3) m in the link frame (NaN when none).
        point_world: The same in m, world.
        force: (N, 3) or (N, C, 3) N, world axes (zero when none).
        uncertainty: (N,) or (N, C) m.
        ambiguous: (N,) or (N, C) bool: cannot be told apart (docs/contact.md).
        cost: (N,) noise-normalised misfit of the answer at the sample.
        residual: (N, nv) the residual used, N m.
        particles: (N, n_particles, 3) world positions of the particles when recorded, else None.
        settings: How it was made (``settings["events"]``, ``settings["pairs"]``: why flagged).
        body: (N,) index into ``bodies`` of the rigid body touched (the links fixed to one
            joint, which the residual cannot tell apart), -1 when none.
        bodies: Per rigid body, the names of its links.
        force_uncertainty: (N,) N: radius about ``force`` holding the true force at 95 %; NaN
            when not detected, inf when the point lies on a link that was not searched.
        n_contacts: (N,) contacts reported (two-contact search, else None).
        single_misfit: (N,) one contact's misfit over its chi-square limit (two-contact search).
        alternatives: Per two-contact segment ``(start, stop, slot)``: world points (its middle
            sample) that explain it as well, best first.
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
    body: np.ndarray | None = None
    bodies: list[tuple[str, ...]] = field(default_factory=list)
    force_uncertainty: np.ndarray | None = None
    n_contacts: np.ndarray | None = None
    single_misfit: np.ndarray | None = None
    alternatives: dict[tuple[int, int, int], np.ndarray] = field(default_factory=dict)

    @property
    def n_slots(self) -> int:
        """Contacts per sample the arrays hold: 1 without a contacts axis."""
        return 1 if np.ndim(self.link) == 1 else int(np.shape(self.link)[1])

    def contact(self, slot: int) -> Localization:
        """One contact slot as a result without a contacts axis (``detected``: the slot holds
        a contact)."""
        if not (isinstance(slot, (int, np.integer)) and 0 <= slot < self.n_slots):
            raise InvalidParameter("slot", slot, "use 0 (the first contact)"
                                   + (" or 1 (the second)" if self.n_slots > 1 else ""))
        if self.n_slots == 1:
            return self
        return Localization(self.t, self.link[:, slot] >= 0, self.link[:, slot].copy(),
                            list(self.links), self.point_link[:, slot].copy(),
                            self.point_world[:, slot].copy(), self.force[:, slot].copy(),
                            self.uncertainty[:, slot].copy(), self.ambiguous[:, slot].copy(),
                            self.cost.copy(), self.residual, settings=dict(self.settings))

    def link_names(self, slot: int = 0) -> list[str]:
        """Per-sample link name of a slot (``""`` when none)."""
        return [self.links[i] if i >= 0 else "" for i in self.contact(slot).link]


# ---------------------------------------------------------------------- the filter
class ContactLocalizer:
    """Streaming single-contact localizer: :meth:`update` ``(t, q, v, tau)`` like the observer,
    or :meth:`step` ``(q, residual)`` when the residual comes from elsewhere.

    Args:
        robot: The observer's model.
        links: Candidate links (default: every link with collision geometry).
        settings: The :class:`~.settings.LocalizerSettings` (default its defaults); keyword
            ``options`` replace single fields (``mu=0.3``).
        surface: A sampled :class:`Surface` (default: sampled from the URDF at ``spacing``).
        detector: A :class:`~forceobs.observers.contact.online.ContactDetector` (same gain and
            friction) whose uncertainty-aware alarm, isolation and noise :meth:`update` uses
            instead of the constant ``threshold`` (it runs its own observer).
    """

    def __init__(self, robot: Robot, links: list[str] | None = None,
                 settings: LocalizerSettings | None = None, *, surface: Surface | None = None,
                 detector: ContactDetector | None = None, **options: Any) -> None:
        self.settings = st = with_options(settings or LocalizerSettings(), options)
        mu, n_facets, n_particles, memory = st.mu, st.n_facets, st.n_particles, st.memory
        grid_chunk, onset_chunk, n_corr, score_every = (st.grid_chunk, st.onset_chunk,
                                                        st.n_corr, st.score_every)
        self.robot = robot
        self.model = robot.model
        nv = robot.nv
        self.mu = positive("mu", mu, "friction coefficient must be > 0 (e.g. 0.5)")
        if not (isinstance(n_facets, (int, np.integer)) and n_facets >= 3):
            raise InvalidParameter("n_facets", n_facets, "the cone needs >= 3 edges")
        if not (isinstance(n_particles, (int, np.integer)) and n_particles >= 4):
            raise InvalidParameter("n_particles", n_particles, "use at least 4 particles")
        self.n_particles = int(n_particles)
        self.memory = None if memory is None else positive(
            "memory", memory, "the evidence time constant in s must be > 0 (or None)")
        if not (isinstance(grid_chunk, (int, np.integer)) and grid_chunk >= 1):
            raise InvalidParameter("grid_chunk", grid_chunk, "grid points per step, >= 1")
        self.grid_chunk = int(grid_chunk)
        if not (isinstance(onset_chunk, (int, np.integer)) and onset_chunk >= 1):
            raise InvalidParameter("onset_chunk", onset_chunk, "grid points per update, >= 1")
        self.onset_chunk = int(onset_chunk)
        self.n_explore = max(2, self.n_particles // 20)
        self.ambiguity_radius = positive("ambiguity_radius", st.ambiguity_radius,
                                                "a distance > 0 m, e.g. 0.02")
        self.ambiguity_cost = positive("ambiguity_cost", st.ambiguity_cost,
                                              "a cost margin > 0, e.g. 4")
        self.threshold = per_joint("threshold", st.threshold, nv, bound="> 0", unit="N m")
        self.noise_std = None if st.noise_std is None else per_joint(
            "noise_std", st.noise_std, nv, bound="> 0", unit="N m")
        self.n_corr = None if n_corr is None else positive("n_corr", n_corr, "> 0")
        self.surface = surface if surface is not None else surface_from_robot(
            robot, links, spacing=st.spacing, seed=st.seed)
        #: The point-contact core: cones, tangents, per-link index, kinematics, Jacobians.
        self.core = core = ContactSurface(robot, self.surface, self.mu, n_facets)
        S = self.surface
        self.names = S.names
        self.bodies = core.bodies
        self.cell = 0.6 * S.spacing if st.refine else 0.0
        self._neighbours = self._neighbour_table(S, k=8)
        self._rng = np.random.default_rng(st.seed)
        self._coarse = coarse_sample(len(S), max(self.n_particles, int(st.n_init)), self._rng)
        self.ambiguity_every = 5
        if score_every is not None and not (isinstance(score_every, (int, np.integer))
                                            and score_every >= 1):
            raise InvalidParameter("score_every", score_every, "samples between scorings, >= 1")
        self.score_every = None if score_every is None else int(score_every)
        self.model_noise = bool(st.model_noise)
        self.detector = detector
        self.observer = MomentumObserver(robot, gain=st.gain, friction=st.friction,
                                         method=st.method, torque_hold=st.torque_hold)
        self._gain = float(np.min(np.atleast_1d(st.gain)))
        self.reset()
        self._warm_up()

    # ------------------------------------------------------------------ set-up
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
        self._stages: list[np.ndarray] = []
        self._var = np.zeros(self.robot.nv)
        self._nvar = 0
        self._t_prev: float | None = None
        self._h: float | None = None
        self._since = 0
        self.last = ContactEstimate()

    def _warm_up(self) -> None:
        """Load the compiled kernels now (from numba's cache, or compiled on this machine's
        first use), not at the first contact of an online loop, where it would cost 0.1-10 s."""
        kin = self.core.kinematics(self.robot.neutral())
        z = np.zeros(self.robot.nv)
        self._scores(np.array([0]), kin, z, np.ones_like(z))
        self._scores(np.array([0]), kin, z, np.ones_like(z), at=kin.o[[self.core.pslot[0]]])
        c = self.core
        points_near_line(self.surface.points, self.surface.normals, c.start, c.order,
                         np.array([0]), c.centre, c.centre, 0.0, 0.0, 0.0)
        greedy_representatives(np.zeros((1, 3)), 1.0)
        cone_lsq(np.eye(3)[None], np.zeros((1, 3)), 0.0, self.core.edges[:1])
        self.core.jacobians([0], kin, d=np.zeros((1, 3)))

    # ------------------------------------------------------------------ core
    def _scores(self, idx: np.ndarray, kin: Kinematics, r: np.ndarray, sigma: np.ndarray,
                at: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`.ContactSurface.scores` with this localizer's cell (``refine``)."""
        return self.core.scores(idx, kin, r, sigma, at, self.cell)

    def _residual(self, residual: ArrayLike) -> np.ndarray:
        r = np.asarray(residual, float)
        nv = self.robot.nv
        if r.shape != (nv,) or not math.isfinite(float(r.sum())):
            raise InvalidParameter("residual", r.tolist() if r.size <= 32 else r.shape,
                                   f"give {nv} finite joint torques in N m")
        return r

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
        deeper ones (a push through the deeper joints' axes loads only up to it); its
        model-error bound widens the residual's uncertainty per sample (a joint that stands
        still may hold any friction in its band: its equation then weighs little).
        """
        sigma = None
        if self.detector is not None:
            st = self.detector.update(t, q, v, tau)
            r = st.residual
            if detected is None:
                detected = bool(st.detected)
            if candidates is None and st.link > 0:
                candidates = [li for li, j in enumerate(self.surface.joints) if j >= st.link]
            if self.noise_std is None:
                self.noise_std = np.maximum(np.asarray(self.detector.sigma, float), 1e-6)
            if self.model_noise:
                sigma = model_sigma(self.noise_std, st.bound - self.detector.margin)
        else:
            r = self.observer.update(t, q, v, tau)
        if self._t_prev is not None:
            self._h = float(t) - self._t_prev
        self._t_prev = float(t)
        return self.step(np.asarray(q, float), r, detected=detected, candidates=candidates,
                         sigma=sigma)

    def step(self, q: np.ndarray, residual: np.ndarray, detected: bool | None = None,  # noqa: PLR0913
             candidates: list[int] | None = None, h: float | None = None,
             sigma: np.ndarray | None = None) -> ContactEstimate:
        """One localization step from a residual ``(nv,)`` N m at configuration ``q``.

        Args:
            detected: Contact detected at this sample (default ``max |r| > threshold``).
            candidates: Link indices allowed (e.g. from an isolation), default all.
            h: Sample interval in s (for the residual's correlation), default the last seen.
            sigma: The residual's uncertainty per joint at this sample (nv,) in N m (default
                ``noise_std`` or the running estimate).

        Raises:
            InvalidParameter: A residual or ``sigma`` of the wrong size or not finite (or a
                ``sigma`` not > 0): the compiled scoring would turn it into weights of NaN.
        """
        r = self._residual(residual)
        nv = self.robot.nv
        if sigma is not None:
            sg = np.asarray(sigma, float)
            if sg.shape != (nv,) or not math.isfinite(float(sg.sum())) or (sg <= 0).any():
                raise InvalidParameter("sigma", sg.tolist() if sg.size <= 32 else sg.shape,
                                       f"give {nv} finite uncertainties > 0 in N m")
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
            self._stages = []
            self.last = ContactEstimate()
            return self.last
        sigma = self._sigma() if sigma is None else np.asarray(sigma, float)
        kin = self.core.kinematics(q)
        self._kin = kin
        nc = self._ncorr()
        every = self.score_every if self.score_every is not None else max(1, int(nc))
        self._since += 1
        if self.particles is not None and self._since < every and not self._stages:
            return self._carry(kin, r, sigma)
        elapsed, self._since = max(1, self._since), 0
        S = self.surface
        P = self.n_particles
        rng = self._rng
        if self.particles is None:            # onset: the coarse grid, in interleaved parts
            pool = self._coarse
            if candidates is not None:
                allowed = np.isin(S.link[pool], np.asarray(candidates, int))
                pool = pool[allowed] if allowed.any() else pool
            self._pool = pool
            self._grid_acc = np.full(len(pool), np.inf)
            self._rr = 0
            n_parts = -(-len(pool) // self.onset_chunk)
            self._stages = [np.arange(j, len(pool), n_parts) for j in range(n_parts)]
        if self._stages:
            # one part of the grid per update (the update's work stays bounded), scored with
            # the best points of the parts before, all at this sample (the residual grows over
            # a push's ramp: costs of different samples do not compare); the particles are
            # drawn from them
            pool, ga = self._pool, self._grid_acc
            seen = np.flatnonzero(np.isfinite(ga))
            cand = np.concatenate([self._stages.pop(0), seen[np.argsort(ga[seen])[:P]]])
            f_c, c_c, pw_c = self._scores(pool[cand], kin, r, sigma)
            ga[cand] = c_c
            pick = _draw(rng, _softmin(c_c, nc), P)
            self.particles, self.acc = pool[cand[pick]], c_c[pick]
            f, cost, pw = f_c[pick], c_c[pick], pw_c[pick]
        else:
            # the residual is correlated over n_corr samples (the observer's filter): the
            # particles are scored every `every` samples, each score counting for the samples
            # since the last one (the same evidence per second as scoring every sample)
            decay = math.exp(-(self._h or 0.0) * elapsed / self.memory) if self.memory else 1.0
            pool = self._pool
            # set with the particles at the onset
            assert self.acc is not None and self.particles is not None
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
            src = _draw(rng, w, nb - half)
            ga = self._grid_acc
            g = _draw(rng, _softmin(ga, nc), half)
            parts[bad] = np.concatenate([parts[src], pool[g]])
            acc[bad] = np.concatenate([acc[src], acc.min() + (ga[g] - ga.min())])
            # a step to a neighbouring surface point
            move = rng.random(P) < 0.5
            parts[move] = self._neighbours[parts[move],
                                           rng.integers(0, self._neighbours.shape[1],
                                                        int(move.sum()))]
            m = min(self.grid_chunk * elapsed, len(pool))
            chunk = (self._rr + np.arange(m)) % len(pool)
            self._rr = int((self._rr + m) % len(pool))
            # copies share a point: each distinct point is scored once
            uniq, inv = np.unique(parts, return_inverse=True)
            f, cost, pw = self._scores(np.concatenate([uniq, pool[chunk]]), kin, r, sigma)
            nu = len(uniq)
            ga *= decay
            ga[chunk] += cost[nu:] * (len(pool) / m)
            f, cost, pw = f[inv], cost[inv], pw[inv]
            self.particles, self.acc = parts, acc * decay + cost * elapsed
        w = _softmin(self.acc, nc)
        self.last = self._estimate(w, pw, f, cost, kin, r, sigma)
        return self.last

    def _carry(self, kin: Kinematics, r: np.ndarray, sigma: np.ndarray) -> ContactEstimate:
        """Between two scorings: the estimate's point (fixed on its link) with its force
        re-solved at this sample; link, uncertainty and alternatives carried."""
        last = self.last
        f, c, p = self.core.point_fit(self._best, self._best_joint, kin, r, sigma)
        self.last = ContactEstimate(True, last.link, last.link_name, last.point_link, p, f,
                                    last.uncertainty, last.ambiguous, last.alternatives, c,
                                    last.body, last.body_links)
        return self.last

    def _force_extent(self, link: int, d_joint: np.ndarray, kin: Kinematics, sigma: np.ndarray,
                      force: np.ndarray) -> float:
        """Radius in N of the force's 95 % region at point ``d_joint`` of link ``link``: the
        noise's along the directions the point's Jacobian reaches, and along those it does not
        (a force through a spherical shoulder's centre gives no torque), how far the force
        ``force`` (world axes) can go and stay inside the point's friction cone (the normal of
        the link's nearest surface sample); inf where the cone does not bound it."""
        A = self.core.jacobians([self.core.jslot[link]], kin, d=d_joint, sigma=sigma)[0]
        G = A @ A.T
        rank = int(np.linalg.matrix_rank(G))
        if rank == 3:
            return _force_radius(np.linalg.inv(G))
        if rank == 0:
            return math.inf
        lam, V = np.linalg.eigh(G)
        S = self.surface
        own = np.flatnonzero(S.link == link)
        near = own[np.argmin(np.linalg.norm(S.points[own] - d_joint, axis=1))]
        normal = kin.R[self.core.jslot[link]] @ S.normals[near]
        reach = cone_reach(force, V[:, :3 - rank], normal, self.mu)
        return math.hypot(_FORCE_Z * math.sqrt(1.0 / lam[3 - rank]), reach)

    def _ncorr(self) -> float:
        if self.n_corr is not None:
            return self.n_corr
        if self._h is None:
            return 1.0
        return max(1.0, 1.0 / (self._gain * self._h))

    def _estimate(self, w: np.ndarray, pw: np.ndarray, f: np.ndarray, cost: np.ndarray,
                  kin: Kinematics, r: np.ndarray, sigma: np.ndarray) -> ContactEstimate:
        """The rigid body (the links of one joint: the residual cannot tell them apart) with
        the largest weight, its particle nearest the weighted mean, and that particle's link."""
        S = self.surface
        assert self.particles is not None         # called by step() after the particles moved
        slots = self.core.pslot[self.particles]
        bw = np.bincount(slots, weights=w, minlength=len(self.core.joint_ids))
        body = int(np.argmax(bw))
        sel = np.flatnonzero(slots == body)
        wl = w[sel] / w[sel].sum()
        mean = wl @ pw[sel]
        i = int(sel[np.argmin(np.sum((pw[sel] - mean) ** 2, axis=1))])
        best = int(self.particles[i])
        li = int(S.link[best])
        p, fi, ci = pw[i], f[i], float(cost[i])
        spread = float(np.sqrt(w @ np.sum((pw - p) ** 2, axis=1)))
        self._since_alt = getattr(self, "_since_alt", 0) + 1
        if self._stages:               # the onset's grid not all seen yet: provisional
            self._alts, self._since_alt = np.zeros((0, 3)), self.ambiguity_every
        elif self.last.link != li or self._since_alt >= self.ambiguity_every:
            self._alts = self._alternatives(fi, p, ci, kin, r, sigma)
            self._since_alt = 0
        alts = self._alts
        few = min(self.core.moving[li], _loaded_joints(r, sigma)) < 4
        ambiguous = spread > self.ambiguity_radius or len(alts) > 0 or few or bool(self._stages)
        if few:                        # anywhere on the link: its RMS radius, not the particles'
            spread = max(spread, float(self.core.extent[li]))
        self._best = best
        self._best_joint = kin.R[body].T @ (p - kin.o[body])
        return ContactEstimate(True, li, S.names[li], self.core.link_points[best].copy(), p.copy(),
                               fi.copy(), spread, ambiguous, alts, ci, body,
                               self.bodies[body])

    def _alternatives(self, f: np.ndarray, p: np.ndarray, cost: float, kin: Kinematics,
                      r: np.ndarray, sigma: np.ndarray) -> np.ndarray:
        """Surface points on the line of action of ``f`` through ``p`` (more than
        ``ambiguity_radius`` away, within the sampling) into which ``f`` also pushes inside
        their friction cone and whose best push explains the residual within
        ``ambiguity_cost``."""
        fn = float(np.linalg.norm(f))
        if fn < 1e-9:
            return np.zeros((0, 3))
        u = f / fn
        R, o = kin.R, kin.o
        S = self.surface
        # the line in each joint's frame (no per-point rotation of the whole surface); only
        # the links whose bounding sphere it passes through are looked at
        pl = np.einsum("sji,sj->si", R, p - o)[self.core.jslot]            # per link
        ul = np.einsum("sji,j->si", R, u)[self.core.jslot]
        rc = self.core.centre - pl
        ac = np.sum(rc * ul, axis=1)
        reach = self.core.radius + 1.5 * S.spacing
        hit = np.flatnonzero(np.sum(rc * rc, axis=1) - ac * ac < reach * reach)
        if len(hit) == 0:
            return np.zeros((0, 3))
        # ... near it, into which the same force pushes within the friction cone
        cand, along = points_near_line(S.points, S.normals, self.core.start, self.core.order,
                                       hit, pl, ul, 1.5 * S.spacing, self.ambiguity_radius,
                                       1.0 / math.sqrt(1.0 + self.mu * self.mu))
        if len(cand) == 0:
            return np.zeros((0, 3))
        # each candidate moved onto the line (the surface crosses it within the sampling)
        on_line = p + along[:, None] * u
        _, c, pc = self._scores(cand, kin, r, sigma, at=on_line)
        good = c <= cost + self.ambiguity_cost
        if not good.any():
            return np.zeros((0, 3))
        # one representative per cluster (within ambiguity_radius)
        x = pc[good][np.argsort(c[good])]
        return x[greedy_representatives(x, self.ambiguity_radius)]

    def event_point(self, Q: np.ndarray, Rr: np.ndarray, seeds: np.ndarray, sigma: np.ndarray,
                    radius: float = 0.03, stride: int = 5) -> tuple[np.ndarray, np.ndarray]:
        """Surface points near ``seeds`` (within ``radius`` on the same link) and their misfit
        summed over a whole event (samples ``Q (n, nq)``, residuals ``Rr (n, nv)``; every
        ``stride``-th sample, scaled back): the batch search for a contact that stays put."""
        idx = self.core.near(seeds, radius)
        acc = np.zeros(len(idx))
        ks = range(0, len(Q), max(1, int(stride)))
        Sig = np.broadcast_to(np.asarray(sigma, float), np.shape(Rr))
        for k in ks:
            _, c, _ = self._scores(idx, self.core.kinematics(Q[k]), Rr[k], Sig[k])
            acc += c
        return idx, acc * (len(Q) / max(1, len(ks)))

    def fit(self, q: np.ndarray, residual: np.ndarray, sigma: ArrayLike,
            idx: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The best push through each surface point ``idx`` (default all) at configuration
        ``q``: forces (P, 3) in N (world axes), normalised misfits (P,) and world points
        (P, 3) (each sample moved within its cell, see ``refine``)."""
        n = len(self.surface)
        idx = np.arange(n) if idx is None else np.asarray(idx, int).reshape(-1)
        if len(idx) and not (0 <= int(idx.min()) and int(idx.max()) < n):
            raise InvalidParameter("idx", [int(idx.min()), int(idx.max())],
                                   f"surface point indices in 0..{n - 1}")
        sig = per_joint("sigma", sigma, self.robot.nv, bound="> 0", unit="N m")
        return self._scores(idx, self.core.kinematics(np.asarray(q, float)),
                            self._residual(residual), sig)

    def event_search(self, Q: np.ndarray, Rr: np.ndarray, sigma: np.ndarray,  # noqa: PLR0913
                     links: list[int] | None = None, seeds: np.ndarray | None = None,
                     stride: int = 5, n_screen: int = 8, keep: int = 2000
                     ) -> tuple[np.ndarray, np.ndarray]:
        """The misfit summed over a whole event of every surface point of ``links`` (default
        all): screened on ``n_screen`` samples, then the ``keep`` best, those within 40 of the
        best (in independent samples) and the points within 3 cm of ``seeds`` on every
        ``stride``-th sample, scaled to the event's length (docs/contact.md, "Per event").

        Args:
            Q: Joint positions (n, nq) of the event's samples.
            Rr: Residuals (n, nv) in N m.
            sigma: The residual's uncertainty (nv,) or per sample (n, nv) in N m.

        Returns:
            Surface point indices and their summed normalised misfit (same length).
        """
        S = self.surface
        n = len(Q)
        Sig = np.broadcast_to(np.asarray(sigma, float), Rr.shape)
        allowed = np.ones(len(S), bool) if links is None else np.isin(S.link, links)
        idx = np.flatnonzero(allowed)
        if len(idx) == 0:
            idx = np.arange(len(S))
        screen = np.unique(np.linspace(0, n - 1, min(n, max(1, int(n_screen)))).astype(int))
        kins = {}
        acc = np.zeros(len(idx))
        for k in screen:
            kins[int(k)] = self.core.kinematics(Q[k])
            acc += self._scores(idx, kins[int(k)], Rr[k], Sig[k])[1]
        acc *= n / len(screen)
        nc = self._ncorr()
        order = np.argsort(acc)
        chosen = set(order[:keep].tolist())
        chosen.update(np.flatnonzero(acc - acc[order[0]] <= 40.0 * nc).tolist())
        sub = idx[sorted(chosen)]
        if seeds is not None and len(seeds):
            sub = np.union1d(sub, self.core.near(seeds, 0.03))
        ks = range(0, n, max(1, int(stride)))
        acc2 = np.zeros(len(sub))
        for k in ks:
            kin = kins.get(k) or self.core.kinematics(Q[k])
            acc2 += self._scores(sub, kin, Rr[k], Sig[k])[1]
        return sub, acc2 * (n / max(1, len(ks)))

    def event_refine(self, Q: np.ndarray, Rr: np.ndarray, sigma: np.ndarray, i: int,  # noqa: PLR0913
                     stride: int = 5, iterations: int = 4, kins: list | None = None
                     ) -> tuple[np.ndarray, float, np.ndarray]:
        """Move surface point ``i`` along its tangent plane to the least misfit summed over an
        event (Gauss-Newton with each sample's force re-solved; steps of at most one
        ``spacing``, 3 ``spacing`` in all): a contact found between two samples of the surface.

        Args:
            kins: The kinematics of every ``stride``-th sample (to share between starts).

        Returns:
            The point in its joint's frame (3,), its summed misfit (every ``stride``-th
            sample, scaled to the event's length) and the Gauss-Newton information of its two
            tangent coordinates (2, 2) on the same scale (the misfit's half Hessian, in 1/m^2).
        """
        S = self.surface
        Sig = np.broadcast_to(np.asarray(sigma, float), np.shape(Rr))
        ks = list(range(0, len(Q), max(1, int(stride))))
        if kins is None or len(kins) != len(ks):
            kins = [self.core.kinematics(Q[k]) for k in ks]
        T = self.core.tangents[[i]]
        s = int(self.core.pslot[i])
        d0 = S.points[i].copy()
        # the surface the samples cover (the link's, where a contact can be: not past an edge
        # of the tangent plane's face, not into a part a neighbour covers)
        own = S.points[S.link == S.link[i]]

        def on_surface(x: np.ndarray) -> bool:
            return bool(np.min(np.linalg.norm(own - x, axis=1)) <= S.spacing)

        def misfit(dj: np.ndarray, grad: bool) -> tuple[float, np.ndarray, np.ndarray]:
            """Summed misfit at ``dj`` and the Gauss-Newton system of a tangent step with the
            forces re-solved (variable projection: the torque change the force can absorb is
            projected out; the force's span, or its direction when the cone binds)."""
            total, H2s, b2s = 0.0, np.zeros((2, 2)), np.zeros(2)
            for kin, k in zip(kins, ks, strict=True):
                R, o = kin.R[s], kin.o[s]
                f, c, _ = self._scores(np.array([i]), kin, Rr[k], Sig[k],
                                       at=(R @ dj + o)[None])
                total += float(c[0])
                if grad:
                    sg = Sig[k]
                    dw, fw = R @ dj, f[0]
                    A = self.core.jacobians([s], kin, offset=dw, sigma=sg)[0]   # (3, nv)
                    e = Rr[k] / sg - A.T @ fw
                    Gt = -(kin.J_ang[s] / sg).T @ (skew(fw) @ (R @ T[0].T))  # (nv, 2)
                    inside = float(np.linalg.norm(A @ e)) <= 1e-6 * (1.0 + float(
                        np.linalg.norm(A) * np.linalg.norm(e)))
                    span = A.T if inside else (A.T @ fw)[:, None]
                    Qm, _ = np.linalg.qr(span)
                    Gp = Gt - Qm @ (Qm.T @ Gt)
                    H2s += Gp.T @ Gp
                    b2s += Gp.T @ e
            return total, H2s, b2s

        d, (cost, H2, b2) = d0, misfit(d0, True)
        for _ in range(int(iterations)):
            reg = 1e-9 * np.trace(H2) + 1e-300
            step = np.linalg.solve(H2 + reg * np.eye(2), b2)
            nrm = float(np.linalg.norm(step))
            step *= min(1.0, S.spacing / max(nrm, 1e-300))
            for _half in range(6):                # backtracking: the valley is narrow
                trial = d + step @ T[0]
                c_new = misfit(trial, False)[0] if np.linalg.norm(trial - d0) <= \
                    3 * S.spacing and on_surface(trial) else math.inf
                if c_new < cost:
                    break
                step *= 0.5
            else:
                break
            d = trial
            cost, H2, b2 = misfit(d, True)
            if nrm < 1e-4:
                break
        scale = len(Q) / len(ks)
        return d, cost * scale, H2 * scale

    @property
    def particle_positions(self) -> np.ndarray:
        """World positions (P, 3) of the particles at the last step (empty when none)."""
        if self.particles is None:
            return np.zeros((0, 3))
        R, o = self._kin.R, self._kin.o
        slot = self.core.pslot[self.particles]
        return np.einsum("pij,pj->pi", R[slot], self.surface.points[self.particles]) + o[slot]


def uncovered_links(robot: Robot) -> list[tuple[int, str]]:
    """The moving bodies without collision geometry: ``(joint index, link name)`` for each
    joint none of whose links has a collision shape (a push on them is never a candidate)."""
    model = robot.model
    have = {int(o.parentJoint) for o in robot.collision_model().geometryObjects}
    out = []
    for j in range(1, model.njoints):
        if j in have:
            continue
        names = [f.name for f in model.frames
                 if f.parentJoint == j and f.type == pin.FrameType.BODY]
        out.append((j, names[0] if names else model.names[j]))
    return out


def model_sigma(noise: np.ndarray, model_bound: np.ndarray) -> np.ndarray:
    """The residual's uncertainty per joint (and sample): its noise and the model-error bound
    of :mod:`.detect` (friction, a stuck joint's static friction, inertia; ``(..., nv)`` N m)
    taken as an error uniform within the bound (standard deviation ``bound / sqrt(3)``)."""
    return np.sqrt(np.asarray(noise, float) ** 2 + np.asarray(model_bound, float) ** 2 / 3.0)


def stick_weight(v: np.ndarray, still: float, n_corr: float) -> np.ndarray:
    """How many times each sample's static-friction band counts (shaped like ``v``, >= 1).

    A joint that sticks (slower than ``still``) while the arm moves (another joint faster than
    ``still`` over most of the stick) is one the controller pulls through a reversal: its
    friction error ramps over the stick, one error for all of its ``L`` samples, not one per
    correlation time of the residual (``n_corr`` samples). Its band then weighs
    ``sqrt(L / n_corr)`` times over the stick and the residual's decay after it (until the joint
    sticks again). A joint that sticks with the arm at rest holds the arm's load steadily: 1.
    """
    v = np.abs(np.asarray(v, float))
    n, nv = v.shape
    out = np.ones_like(v)
    moving = v > still
    for j in range(nv):
        others = np.delete(moving, j, axis=1).any(axis=1)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], (~moving[:, j]).astype(int), [0]])))
        starts, stops = edges[::2], edges[1::2]
        for i, (a, b) in enumerate(zip(starts, stops, strict=True)):
            if others[a:b].mean() < 0.5:
                continue
            nxt = starts[i + 1] if i + 1 < len(starts) else n
            out[a:nxt, j] = max(1.0, math.sqrt((b - a) / n_corr))
    return out


def _loaded_joints(r: np.ndarray, sigma: np.ndarray, n_sigma: float = 3.0) -> int:
    """Joints from the base up to the last one whose residual stands out of its noise: the
    residual equations that carry the contact (a push through the axes of the joints beyond
    its link loads only up to it, and a deeper point on that line explains it as well)."""
    loud = np.flatnonzero(np.abs(r) > n_sigma * sigma)
    return int(loud[-1]) + 1 if len(loud) else 0


def moving_average(x: np.ndarray, n_win: int) -> np.ndarray:
    """Zero-phase moving average of each column of ``x (n, k)`` over ``n_win`` samples (the
    edges over the samples they have); ``x`` itself when ``n_win <= 1`` or ``n <= n_win``."""
    if n_win <= 1 or len(x) <= n_win:
        return x
    ker = np.ones(n_win)
    norm = np.convolve(np.ones(len(x)), ker, mode="same")
    return np.column_stack([np.convolve(x[:, i], ker, mode="same")
                            for i in range(x.shape[1])]) / norm[:, None]


def _draw(rng: np.random.Generator, w: np.ndarray, k: int) -> np.ndarray:
    """``k`` indices drawn with replacement with probabilities ``w`` (summing to 1), by the
    inverse of the cumulative sum (``Generator.choice(p=w)`` checks ``w`` first: 50-100 us
    on a grid of 2000, a tenth of a real-time update)."""
    c = np.cumsum(w)
    return np.minimum(np.searchsorted(c, rng.random(k) * c[-1], side="right"), len(w) - 1)


def _softmin(cost: np.ndarray, n_corr: float) -> np.ndarray:
    """Normalised weights ``exp(-cost / (2 n_corr))``."""
    w = np.exp(-0.5 * (cost - cost.min()) / n_corr)
    return w / w.sum()


# ---------------------------------------------------------------------- the event's flag
@dataclass
class _Nuisance:
    """The slow part of the model error over one event: per joint ``b0 + b1 tau + b2 s(v)`` in
    N m, each coefficient's prior SD the joint's band / sqrt(3) (docs/contact.md, "The flag's
    evidence"). ``basis`` (n, nv, 3): the regressors per sample and joint; ``precision`` (m,):
    the prior precision of the ``m`` active coefficients; ``cols``: their (joint, regressor)."""

    basis: np.ndarray
    precision: np.ndarray
    cols: np.ndarray

    @classmethod
    def over(cls, t: np.ndarray, v: np.ndarray, band: np.ndarray | None,
             still: float) -> _Nuisance:
        n, nv = v.shape
        tau = (t - 0.5 * (t[0] + t[-1])) / max(0.5 * (t[-1] - t[0]), 1e-12)
        sgn = np.where(np.abs(v) > still, np.sign(v), 0.0)
        basis = np.stack([np.ones((n, nv)), np.broadcast_to(tau[:, None], (n, nv)), sgn],
                         axis=2)
        B = np.zeros(nv) if band is None else np.max(np.asarray(band, float), axis=0)
        joints = np.flatnonzero(B > 0)
        cols = np.array([(j, c) for j in joints for c in range(3)], int).reshape(-1, 2)
        return cls(basis, 3.0 / B[cols[:, 0]] ** 2 if len(cols) else np.zeros(0), cols)

    def columns(self, k: int, w: np.ndarray) -> np.ndarray:
        """The whitened regressors at sample ``k`` (nv, m): row ``j`` is joint ``j``'s."""
        N = np.zeros((len(w), len(self.cols)))
        j, c = self.cols[:, 0], self.cols[:, 1]
        N[j, np.arange(len(j))] = self.basis[k, j, c] / w[j]
        return N


def _point_information(loc: ContactLocalizer, best: int, p_joint: np.ndarray, kins: list,
                       ks: list[int], Rr: np.ndarray, white: np.ndarray, nuis: _Nuisance,
                       scale: float) -> np.ndarray:
    """Fisher information (2, 2) in 1/m^2 of the point's two tangent coordinates over an event:
    the force free at every sample (its span projected out of the tangent derivative, as the
    truth's of ``benchmarks/localize.py``), the slow error ``nuis`` profiled out (Schur
    complement). ``white`` (n, nv) N m: the uncorrelated uncertainty per sample; ``scale``: the
    independent samples each of ``ks`` stands for."""
    s = int(loc.core.pslot[best])
    T = loc.core.tangents[best]                                     # (2, 3) joint frame
    m = len(nuis.cols)
    M = np.zeros((2 + m, 2 + m))
    for kin, k in zip(kins, ks, strict=True):
        w = white[k]
        R = kin.R[s]
        f, _, _ = loc.core.point_fit(best, p_joint, kin, Rr[k], w)
        dw = R @ p_joint
        A = loc.core.jacobians([s], kin, offset=dw, sigma=w)[0]       # (3, nv) whitened
        G = -(kin.J_ang[s] / w).T @ (skew(f) @ (R @ T.T))            # (nv, 2)
        # the force's whole span (a cone constraint gives no local information: a force on
        # its boundary may still turn within a facet)
        Qm, _ = np.linalg.qr(A.T)
        X = np.hstack([G, nuis.columns(k, w)])
        Xp = X - Qm @ (Qm.T @ X)
        M += Xp.T @ Xp
    M *= scale
    if m == 0:
        return M
    M[2:, 2:] += np.diag(nuis.precision)
    return M[:2, :2] - M[:2, 2:] @ np.linalg.solve(M[2:, 2:], M[2:, :2])


def _profiled_misfit(loc: ContactLocalizer, idx: np.ndarray, kins: list, ks: list[int],
                     Rr: np.ndarray, white: np.ndarray, nuis: _Nuisance, scale: float
                     ) -> np.ndarray:
    """Each surface point's misfit over an event in independent samples (chi^2): the best push
    per sample with the residual's uncorrelated uncertainty ``white`` (n, nv), then the model's
    slow error (``nuis``: per-joint offsets within their bands) fitted to what is left, its
    prior included (linearised: the offsets move the force by the projection of the push's
    span). ``scale``: the independent samples each of ``ks`` stands for."""
    idx = np.asarray(idx, int)
    P, m = len(idx), len(nuis.cols)
    slot = loc.core.pslot[idx]
    cost = np.zeros(P)
    g = np.zeros((P, m))
    M = np.zeros((P, m, m))
    ci, cc = (nuis.cols[:, 0], nuis.cols[:, 1]) if m else (np.zeros(0, int), np.zeros(0, int))
    eye = np.eye(Rr.shape[1])
    for kin, k in zip(kins, ks, strict=True):
        w = white[k]
        f_sc, _, pos = loc._scores(idx, kin, Rr[k], w)
        R, o = kin.R[slot], kin.o[slot]
        d = pos - o
        A = loc.core.jacobians(slot, kin, offset=d, sigma=w)               # (P, 3, nv)
        rt = Rr[k] / w
        H = A @ A.transpose(0, 2, 1)
        b = A @ rt
        Hinv = np.linalg.inv(H + 1e-12 * np.trace(H, axis1=1, axis2=2)[:, None, None]
                             * np.eye(3))
        f_ls = np.einsum("pij,pj->pi", Hinv, b)
        f_joint = np.einsum("pji,pj->pi", R, f_ls)
        inside = (np.einsum("pki,pi->pk", loc.core.facets[idx], f_joint) >= 0).all(axis=1)
        f = np.where(inside[:, None], f_ls, f_sc)
        e = rt - np.einsum("pin,pi->pn", A, f)
        cost += np.sum(e * e, axis=1)
        if m == 0:
            continue
        # what the force absorbs of an offset: the projection onto its span (the whole span:
        # a force on the cone's boundary may still turn within a facet)
        X = eye - A.transpose(0, 2, 1) @ Hinv @ A
        Xe = np.einsum("pij,pj->pi", X, e)
        nb = nuis.basis[k]                                               # (nv, 3)
        g += Xe[:, ci] * (nb[ci, cc] / w[ci])
        wn = nb[ci, cc] / w[ci]                                          # (m,)
        M += X[:, ci][:, :, ci] * np.outer(wn, wn)
    cost *= scale
    if m == 0:
        return cost
    g *= scale
    M = M * scale + np.diag(nuis.precision)
    return cost - np.einsum("pi,pi->p", g, np.linalg.solve(M, g[..., None])[..., 0])


# ---------------------------------------------------------------------- batch
@dataclass
class FilterPass:
    """The streaming filter run over a log (:func:`filter_log`), before its events are settled:
    the state :func:`settle_events` and :func:`finish_localization` work on.

    Attributes:
        loc: The :class:`ContactLocalizer` after the last sample.
        log: The log.
        residual: (N, nv) N m, the residual used.
        out: The filter's causal answer per sample (settled events overwrite their rows).
        events: Per event (a run of detected samples) ``(start, stop, seeds, sigma, links)``:
            its samples ``start:stop``, the search's seed points (surface indices), the
            residual's uncertainty per sample (stop - start, nv) N m, its candidate links.
        sigma: (N, nv) N m, the residual's uncertainty per detected sample (0 elsewhere).
        white: (N, nv) N m, its uncorrelated part (noise, a stuck joint's static friction).
        band: (N, nv) N m, the slow part of the model-error band, or None without model noise.
        still: Speed in rad/s under which a joint counts as stuck.
        held: (N, nv) N m, the part of ``white`` a joint stuck while the arm moves adds to its
            static-friction band (:func:`stick_weight`), or None without model noise.
        event_joints: Per event start, the joints the isolation finds consistent.
        detection: ``"model"`` or ``"constant"``.
        settled: Some event was settled (:func:`settle_events` ran).
    """

    loc: ContactLocalizer
    log: JointLog
    residual: np.ndarray
    out: Localization
    events: list[tuple[int, int, np.ndarray, np.ndarray, list[int] | None]]
    sigma: np.ndarray
    white: np.ndarray
    band: np.ndarray | None
    still: float
    event_joints: dict[int, list[int]]
    detection: str
    settled: bool = False
    held: np.ndarray | None = None


def localize_contact(robot: Robot, log: JointLog, links: list[str] | None = None,  # noqa: PLR0913
                     settings: LocalizerSettings | None = None, *,
                     residual: np.ndarray | None = None,
                     detected: np.ndarray | None = None, record_particles: bool = False,
                     refine_events: bool = True, force_smoothing: float = 0.02,
                     detection: str = "model", uncertainty: Uncertainty | None = None,
                     progress: bool = False,
                     noise: JointLog | np.ndarray | None = None, n_sigma: float = 4.0,
                     **kw: Any) -> Localization:
    """Localize the contact at every sample of a log: :func:`filter_log`, then (with
    ``refine_events``) :func:`settle_events` on every event, then :func:`finish_localization`.

    Args:
        robot, log, links, settings, residual, detected, record_particles, detection,
            uncertainty, progress, noise, n_sigma, **kw: As :func:`filter_log`.
        refine_events: Batch answer per event (a run of detected samples,
            :func:`settle_events`: for a contact that stays at one point, a push); ``False``
            keeps the filter's causal answer per sample.
        force_smoothing: With ``refine_events``: window in s of a zero-phase moving average of
            the event's force (0: none).
    """
    _check_smoothing(force_smoothing)
    run = filter_log(robot, log, links, settings, residual=residual, detected=detected,
                     record_particles=record_particles, detection=detection,
                     uncertainty=uncertainty, progress=progress, noise=noise, n_sigma=n_sigma,
                     **kw)
    if refine_events:
        settle_events(run, force_smoothing=force_smoothing, progress=progress)
    return finish_localization(run)


def _check_smoothing(force_smoothing: float) -> None:
    if not (isinstance(force_smoothing, (int, float)) and force_smoothing >= 0):
        raise InvalidParameter("force_smoothing", force_smoothing, "a window >= 0 s, e.g. 0.02")


def filter_log(robot: Robot, log: JointLog, links: list[str] | None = None,  # noqa: PLR0913
               settings: LocalizerSettings | None = None, *,
               residual: np.ndarray | None = None,
               detected: np.ndarray | None = None, record_particles: bool = False,
               detection: str = "model", uncertainty: Uncertainty | None = None,
               progress: bool = False, noise: JointLog | np.ndarray | None = None,
               n_sigma: float = 4.0, **kw: Any) -> FilterPass:
    """The first stage of :func:`localize_contact`: detection, isolation and the streaming
    filter over the whole log, with its events (runs of detected samples) noted for
    :func:`settle_events`.

    Args:
        robot: The observer's model.
        log: The :class:`~forceobs.JointLog`.
        links: Candidate links (default every link with collision geometry).
        residual: The momentum residual (N, nv) N m (default: computed with ``gain``/``friction``).
        detected: Contact flags (N,); default from ``detection``.
        detection: ``"model"``: the uncertainty-aware thresholds of :mod:`.detect` and the
            isolation of :mod:`.isolate` (its candidate links bound the search, its noise
            weights the misfit); ``"constant"``: ``max_j |r_j| > threshold``.
        uncertainty: The :class:`~forceobs.observers.contact.detect.Uncertainty` bands of the
            ``"model"`` detection (default its defaults); with ``model_noise`` they also weigh
            the search and decide what ``ambiguous`` allows for (their stiction part as
            uncorrelated error, the rest as per-joint offsets over an event): give the bands
            your model actually has (e.g. ``Uncertainty.from_intervals``), wider ones flag
            contacts the noise alone would determine.
        record_particles: Keep the particles' world positions per sample (for the view).
        progress: Progress bar on stderr (only on a terminal).
        noise, n_sigma: Where the model detection's noise comes from and its margin in
            sigmas (as :func:`~.detect.thresholds`: a contact-free log, levels per joint, or
            ``None``: measured on the residual).
        settings, **kw: The :class:`~.settings.LocalizerSettings` and keyword overrides of
            its fields (``gain``, ``friction``, ``mu``, ``noise_std``, ``threshold``,
            ``n_particles``, ``spacing``, ``seed``, ...) or ``surface``; ``model_noise`` (default
            True) adds the model-error bound of :func:`~.detect.thresholds` (with
            ``uncertainty``) to the residual's uncertainty per sample, with either detection.
    """
    from forceobs.observers import estimate_residual

    log.validate(robot)
    if detection not in ("model", "constant"):
        raise InvalidParameter("detection", detection, "use 'model' (uncertainty-aware "
                               "thresholds) or 'constant' (max |r| > threshold)")
    loc = ContactLocalizer(robot, links, settings, **kw)
    st = loc.settings
    if residual is None:
        residual = estimate_residual(robot, log, gain=st.gain, friction=st.friction,
                                     method=st.method, torque_hold=st.torque_hold)
    residual = np.asarray(residual, float)
    n, nv = len(log.t), robot.nv
    if residual.shape != (n, nv):
        raise InvalidParameter("residual", residual.shape, f"needs shape ({n}, {nv})")
    iso = None
    th = None
    if (detected is None and detection == "model") or loc.model_noise:
        from forceobs.observers.contact.detect import thresholds

        th = thresholds(robot, log, residual, gain=st.gain, friction=st.friction,
                        method=st.method, torque_hold=st.torque_hold, uncertainty=uncertainty,
                        noise=noise, n_sigma=n_sigma)
    if detected is None and detection == "model":
        from forceobs.observers.contact.detect import detect_in_residual as run_detect
        from forceobs.observers.contact.isolate import isolate

        assert th is not None
        det = run_detect(residual, th)
        detected = det.detected
        iso = isolate(robot, log.q, residual, det)
        if loc.noise_std is None:
            loc.noise_std = np.maximum(np.asarray(th.sigma, float), 1e-6)
    elif detected is None:
        detected = (np.abs(residual) > loc.threshold).any(axis=1)
    # the residual's uncertainty per sample: its noise and, with model_noise, the model-error
    # bound (a joint standing still holds any friction in its band: its equation weighs little)
    sig_k: np.ndarray | None = None
    # for the flag (``_refine_event``): the uncorrelated part of that uncertainty (noise, a stuck
    # joint's static friction) and the slow part's band (friction, inertia: per-joint offsets)
    white_k: np.ndarray | None = None
    band_k: np.ndarray | None = None
    held: np.ndarray | None = None
    still = 0.01
    if th is not None and loc.model_noise:
        if loc.noise_std is None:
            loc.noise_std = np.maximum(np.asarray(th.sigma, float), 1e-6)
        still = float(th.settings.get("uncertainty", {}).get("still_velocity", still))
        stiction = th.parts.get("stiction", np.zeros_like(th.model))
        h_med = float(np.median(np.diff(log.t))) if n > 1 else 1e-3
        nc = loc.n_corr if loc.n_corr is not None else max(1.0, 1.0 / (loc._gain * h_med))
        held = stiction * (stick_weight(log.v, still, nc) - 1.0)
        sig_k = model_sigma(loc.noise_std, th.model + held)
        white_k = model_sigma(loc.noise_std, stiction + held)
        band_k = np.maximum(th.model - stiction, 0.0)
    detected = np.asarray(detected, bool)
    if detected.shape != (n,):
        raise InvalidParameter("detected", detected.shape, f"needs shape ({n},)")
    # per event: the links the isolation finds consistent (union over the event), as the
    # candidates of the search (the batch knows the whole event at its onset)
    cands: list[list[int] | None] = [None] * n
    event_joints: dict[int, list[int]] = {}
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
            event_joints[k] = allowed
            event_links = [li for li, j in enumerate(joints) if j in allowed]
            for kk in range(k, e):
                cands[kk] = event_links or None
            k = e
    out = Localization(log.t.copy(), detected.copy(), np.full(n, -1), list(loc.names),
                       np.full((n, 3), np.nan), np.full((n, 3), np.nan), np.zeros((n, 3)),
                       np.full(n, np.nan), np.zeros(n, bool), np.full(n, np.nan), residual,
                       np.full((n, loc.n_particles, 3), np.nan) if record_particles else None,
                       body=np.full(n, -1), bodies=list(loc.bodies),
                       force_uncertainty=np.full(n, np.nan))
    h = np.diff(log.t)
    it = range(n)
    if progress:
        import sys

        from tqdm import tqdm

        it = tqdm(it, file=sys.stderr, unit="sample", desc="localize: filter", mininterval=0.5,
                  disable=not sys.stderr.isatty())
    events: list[tuple[int, int, np.ndarray, np.ndarray, list[int] | None]] = []
    white_rows = np.zeros((n, nv))
    body_rows = np.full(n, -1)
    out.body = body_rows
    start = None
    sig_rows = np.zeros((n, nv))
    for k in it:
        est = loc.step(log.q[k], residual[k], detected=bool(detected[k]), candidates=cands[k],
                       h=float(h[k - 1]) if k else (float(h[0]) if len(h) else None),
                       sigma=None if sig_k is None else sig_k[k])
        if not est.detected:
            continue
        sig_rows[k] = loc._sigma() if sig_k is None else sig_k[k]
        white_rows[k] = sig_rows[k] if white_k is None else white_k[k]
        if start is None or not detected[k - 1]:
            start = k
        if k == n - 1 or not detected[k + 1]:
            # seeds: the particles, best first, then the grid's best (other regions the
            # evidence supports as well must enter the event's search and its spread)
            assert loc.particles is not None and loc.acc is not None   # est.detected
            order = np.argsort(loc.acc)
            grid = loc._pool[np.argsort(loc._grid_acc)[:40]]
            events.append((start, k + 1, np.concatenate([loc.particles[order], grid]),
                           sig_rows[start:k + 1].copy(), cands[k]))
        out.link[k] = est.link
        out.point_link[k], out.point_world[k], out.force[k] = (est.point_link, est.point_world,
                                                               est.force)
        out.uncertainty[k], out.ambiguous[k], out.cost[k] = (est.uncertainty, est.ambiguous,
                                                             est.cost)
        body_rows[k] = est.body
        if out.particles is not None:          # record_particles
            out.particles[k] = loc.particle_positions
    return FilterPass(loc, log, residual, out, events, sig_rows, white_rows, band_k, still,
                      event_joints, detection, held=held)


def settle_events(run: FilterPass, within: list[tuple[int, int]] | None = None, *,
                  force_smoothing: float = 0.02, progress: bool = False) -> None:
    """The second stage of :func:`localize_contact`: the batch answer of each event of ``run``
    (in place on ``run.out``), or of those that lie within one of the sample ranges
    ``within`` (``(start, stop)``; the others keep the filter's answer, each settled event
    gets the same answer as when all are).

    Per event: the surface point with the least misfit summed over the whole event, searched
    over every point of the event's candidate links and moved along the surface to its
    optimum, then its force per sample, smoothed over ``force_smoothing`` s (zero-phase, 0:
    none); ``ambiguous`` and the uncertainty from the event's consistent set
    (``settings["events"]`` says why). docs/contact.md has the method.
    """
    _check_smoothing(force_smoothing)
    loc, log, residual, out = run.loc, run.log, run.residual, run.out
    todo = [e for e in run.events if within is None
            or any(s0 <= e[0] and e[1] <= s1 for s0, s1 in within)]
    run.settled = True
    bar = None
    if progress and todo:
        import sys

        from tqdm import tqdm

        bar = tqdm(total=sum(b - a for a, b, *_ in todo), file=sys.stderr, unit="sample",
                   desc="localize: settling events", mininterval=0.5,
                   disable=not sys.stderr.isatty())
    for a, b, seeds, sigma, ev_links in todo:
        _refine_event(loc, log, residual, out, a, b, seeds, sigma, force_smoothing,
                      ev_links, white=run.white[a:b],
                      held=None if run.held is None else run.held[a:b],
                      band=None if run.band is None else run.band[a:b], still=run.still)
        if bar is not None:
            bar.update(b - a)
    if bar is not None:
        bar.close()


def finish_localization(run: FilterPass) -> Localization:
    """The last stage of :func:`localize_contact`: the force's uncertainty where no event
    search set it, the flags of contacts that may lie on links without collision geometry,
    and ``settings``; returns ``run.out``."""
    loc, log, out, robot = run.loc, run.log, run.out, run.loc.robot
    events, event_joints, sig_rows = run.events, run.event_joints, run.sigma
    refine_events, detection = run.settled, run.detection
    # the force's uncertainty where no event search set it (short events): the residual's
    # uncertainty through the estimated point's Jacobian
    assert out.force_uncertainty is not None
    for k in map(int, np.flatnonzero(out.detected & (out.link >= 0)
                                     & np.isnan(out.force_uncertainty))):
        li = int(out.link[k])
        d = loc.surface.to_joint_frame(loc.model, li, out.point_link[k])
        out.force_uncertainty[k] = loc._force_extent(li, d, loc.core.kinematics(log.q[k]),
                                                     sig_rows[k], out.force[k])
    # links that move but carry no collision geometry: a contact on one nearer the base that
    # the isolation finds consistent (the residual then stands out on its joints only, and a
    # force on the estimated link through the axes beyond gives the same torques) is not
    # among the candidates: the estimated link is not determined because it is the only one
    bare = uncovered_links(robot)
    for a, b, _seeds, _sigma, _links in events:
        joints_ok = event_joints.get(a)
        li = int(out.link[b - 1])
        j_est = int(loc.surface.joints[li]) if li >= 0 else robot.model.njoints
        near = [name for j, name in bare
                if j < j_est and (joints_ok is None or j in joints_ok)]
        reach = 0.0
        if near:
            # the point may be on any of them: at least as far as their joints' origins
            out.ambiguous[a:b] = True
            km = (a + b) // 2
            snap = robot.dynamics.at(log.q[km])
            origins = snap.translations([joint_frame(robot, j) for j, name in bare
                                         if name in near])
            p = out.point_world[km]
            if np.isfinite(p).all():
                reach = float(np.max(np.linalg.norm(origins - p, axis=1)))
                out.uncertainty[a:b] = np.maximum(out.uncertainty[a:b], reach)
            out.force_uncertainty[a:b] = np.where(out.detected[a:b], np.inf, np.nan)
        for ev in out.settings.get("events", []):
            if ev.get("start") == float(log.t[a]):
                ev["uncovered_candidates"] = near
                ev["ambiguous"] = bool(ev["ambiguous"] or near)
                if near and ev.get("uncertainty") is not None:
                    ev["uncertainty"] = max(float(ev["uncertainty"]), reach)
                if near:                  # shares among the candidates only: not a confidence
                    ev["link_confidence"] = None
                    ev["force_uncertainty"] = None     # the force of a point not searched
    out.settings = {"links": list(loc.names), "mu": loc.mu, "n_particles": loc.n_particles,
                    "links_without_geometry": [name for _, name in bare],
                    "events": out.settings.get("events", []),
                    "refine_events": bool(refine_events), "detection": detection,
                    "spacing": loc.surface.spacing, "threshold": loc.threshold.tolist(),
                    "noise_std": None if loc.noise_std is None else loc.noise_std.tolist(),
                    "ambiguity_radius": loc.ambiguity_radius,
                    "ambiguity_cost": loc.ambiguity_cost, "model_noise": loc.model_noise}
    return out


#: chi^2 of the point's 95 % region (two tangential coordinates: chi^2_2(0.95)) and its radius
#: in standard deviations.
_POINT_CHI2 = 5.9915
_POINT_Z = 2.4477
#: Radius in standard deviations of a 95 % region of a 3-D Gaussian (sqrt of chi^2_3(0.95)).
_FORCE_Z = 2.7955


def cone_reach(force: np.ndarray, null: np.ndarray, normal: np.ndarray, mu: float) -> float:
    """How far in N ``force`` (3,) can move along the directions ``null`` (3, k), k = 1 or 2
    (columns: unit, orthogonal), and stay inside the friction cone of half-angle ``atan(mu)``
    around ``-normal`` (``-normal . f >= |f| / sqrt(1 + mu^2)``): the largest over the
    directions (both signs; 72 of the plane for k = 2); inf when one of them stays inside for
    ever (it lies in the cone) or k = 3."""
    f0 = np.asarray(force, float)
    N = np.asarray(null, float).reshape(3, -1)
    if N.shape[1] >= 3:
        return math.inf
    if N.shape[1] == 1:
        dirs = np.stack([N[:, 0], -N[:, 0]])
    else:
        ang = np.linspace(0.0, 2 * np.pi, 72, endpoint=False)
        dirs = np.cos(ang)[:, None] * N[:, 0] + np.sin(ang)[:, None] * N[:, 1]
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    c2 = 1.0 / (1.0 + mu * mu)
    a0 = max(float(-n @ f0), 0.0)
    cq = max(a0 * a0 - c2 * float(f0 @ f0), 0.0)     # >= 0: the force is in its cone
    out = 0.0
    for d in dirs:
        # inside at f0 + s d: a(s) = a0 + a1 s >= 0 and q(s) = aq s^2 + bq s + cq >= 0
        a1 = float(-n @ d)
        aq = a1 * a1 - c2 * float(d @ d)
        bq = 2.0 * (a0 * a1 - c2 * float(f0 @ d))
        if a1 > 0 and aq >= 0:
            return math.inf                        # d lies in the cone: no bound
        s_a = a0 / -a1 if a1 < 0 else math.inf
        disc = bq * bq - 4.0 * aq * cq
        if aq < 0:
            s_q = (-bq - math.sqrt(max(disc, 0.0))) / (2.0 * aq)
        elif disc > 0 and bq < 0:
            s_q = (-bq - math.sqrt(disc)) / (2.0 * aq) if aq > 0 else -cq / bq
        else:
            s_q = math.inf
        out = max(out, min(s_a, max(s_q, 0.0)))
    return out


def _force_radius(cov: np.ndarray) -> float:
    """Radius in N of a sphere holding 95 % of a force error of covariance ``cov`` (3, 3): the
    95 % chi^2_3 radius along its largest axis (inf when not finite)."""
    if not np.isfinite(cov).all():
        return math.inf
    return _FORCE_Z * math.sqrt(max(float(np.linalg.eigvalsh(cov)[-1]), 0.0))


def _refine_event(loc: ContactLocalizer, log: JointLog, residual: np.ndarray, out: Localization,  # noqa: PLR0913
                  a: int, b: int, seeds: np.ndarray, sigma: np.ndarray,
                  force_smoothing: float, links: list[int] | None = None, *,
                  white: np.ndarray | None = None, band: np.ndarray | None = None,
                  still: float = 0.01, held: np.ndarray | None = None) -> None:
    """Settle one event (samples ``a:b``, in place on ``out``; :func:`settle_events`, method in
    docs/contact.md "Per event"). The search weighs each sample by ``sigma`` (n, nv) N m (noise
    and the whole model-error band); the flag's evidence by ``white`` (its uncorrelated part)
    with the slow part ``band`` profiled out (:class:`_Nuisance`); ``still``: speed in rad/s
    under which a joint counts as stuck; ``held``: what a joint stuck while the arm moves adds
    to its band (its friction error is no load)."""
    body_rows = out.body if out.body is not None else np.full(len(out.t), -1)
    S = loc.surface
    if b - a < 5:
        return
    Q, Rr = log.q[a:b], residual[a:b]
    sig = np.broadcast_to(np.asarray(sigma, float), Rr.shape)
    h = float(np.median(np.diff(log.t[a:b]))) if b - a > 1 else 1e-3
    nc = loc.n_corr if loc.n_corr is not None else max(1.0, 1.0 / (loc._gain * h))
    # every 2 n_corr-th sample: two correlation times of the residual apart
    stride = max(1, int(round(2 * nc)))
    idx, acc = loc.event_search(Q, Rr, sig, links, seeds, stride=stride)
    # the best few distinct samples, each moved within the surface to its least misfit (a
    # sharp optimum between the samples may rank a few places down): the least wins
    ks = list(range(0, len(Q), stride))
    kins = [loc.core.kinematics(Q[k]) for k in ks]
    starts: list[int] = []
    for j in np.argsort(acc)[:60]:
        if all(np.linalg.norm(S.points[idx[j]] - S.points[idx[m]]) > 0.005
               or S.link[idx[j]] != S.link[idx[m]] for m in starts):
            starts.append(int(j))
        if len(starts) >= 4:
            break
    refined = [loc.event_refine(Q, Rr, sig, int(idx[j]), stride=stride, kins=kins)
               for j in starts]
    pick = int(np.argmin([r[1] for r in refined]))
    ib = starts[pick]
    best = int(idx[ib])
    p_joint, best_cost, info = refined[pick]    # on the same samples as the search's
    acc = acc.copy()
    acc[ib] = min(acc[ib], best_cost)
    # evidence against each point in chi^2, with the search's weights (for the force below)
    chi_est = np.maximum(acc - acc[ib], 0.0) / nc
    if white is None and band is None:           # the search's weights are the flag's
        chi = chi_est
        info = info / nc
    else:
        # the flag's evidence: the uncorrelated uncertainty, the slow model error profiled out
        wv = sig if white is None else np.broadcast_to(np.asarray(white, float), Rr.shape)
        nuis = _Nuisance.over(log.t[a:b], log.v[a:b], band, still)
        scale = len(Q) / len(ks) / nc
        # screened on 8 of the samples first (as the search): the points within 40 of the
        # best there, and the 500 best, are then summed over all of them
        sk = sorted(set(np.linspace(0, len(ks) - 1, min(len(ks), 8)).astype(int).tolist()))
        prof = _profiled_misfit(loc, idx, [kins[j] for j in sk], [ks[j] for j in sk], Rr, wv,
                                nuis, scale * len(ks) / len(sk))
        keep = np.union1d(np.flatnonzero(prof - prof.min() <= 40.0),
                          np.append(np.argsort(prof)[:500], ib))
        prof_all = np.full(len(idx), np.inf)
        prof_all[keep] = _profiled_misfit(loc, idx[keep], kins, ks, Rr, wv, nuis, scale)
        chi = np.maximum(prof_all - prof_all.min(), 0.0)
        info = _point_information(loc, best, p_joint, kins, ks, Rr, wv, nuis, scale)
    # distances to the best at the event's middle sample (any link: world positions)
    kin = loc.core.kinematics(Q[len(Q) // 2])
    slot = loc.core.pslot[idx]
    pw = np.einsum("pij,pj->pi", kin.R[slot], S.points[idx]) + kin.o[slot]
    dist = np.linalg.norm(pw - pw[ib], axis=1)
    consistent = chi <= loc.ambiguity_cost
    far = consistent & (dist > loc.ambiguity_radius)
    # uncertainty: the local standard deviation of the point (the misfit's curvature along
    # the surface, in independent samples); where the consistent set reaches beyond
    # ambiguity_radius, its evidence-weighted RMS distance when larger
    li = int(S.link[best])
    lam = float(np.linalg.eigvalsh(info)[0])
    spread = 1.0 / math.sqrt(lam) if lam > 0 else math.inf
    if not spread <= loc.core.extent[li]:        # flat along the surface: anywhere on the link
        spread = float(loc.core.extent[li])
    # the stated uncertainty: the radius of the point's 95 % region, the surface points whose
    # evidence is within chi^2_2(0.95) of the best (farthest of them, any link), and at least
    # the local standard deviation's 95 % radius (a region inside the sampling's cells)
    region = chi <= _POINT_CHI2
    stated = max(min(_POINT_Z * spread, float(loc.core.extent[li])),
                 float(dist[region].max()) if region.any() else 0.0)
    if far.any():
        wc = np.exp(-0.5 * chi[consistent])
        spread = max(spread, float(np.sqrt(np.sum(wc * dist[consistent] ** 2) / wc.sum())))
    # fewer than four joints move the link, or the residual stands out of its noise on fewer
    # than four joints from the base: fewer equations than a force and a point have unknowns
    # (a deeper link also fits the noise of its extra joints: it wins by chance, not evidence)
    # (against the noise, and where a joint sticks while the arm moves, its held friction: that
    # error is no load)
    noise = loc.noise_std if loc.noise_std is not None else np.median(sig, axis=0)
    unc = np.broadcast_to(noise, Rr.shape) if held is None else model_sigma(noise, held)
    loaded = _loaded_joints(np.mean(np.abs(Rr) / unc, axis=0), np.ones(Rr.shape[1]))
    few = min(loc.core.moving[li], loaded) < 4
    # and points on the line of action of the force at the middle of the event, into which
    # it pushes within their cones, with the same torques (the same rigid body, or a plate
    # in front of a link): the residual cannot tell them apart however long the event
    km = len(Q) // 2
    kin_m = loc.core.kinematics(Q[km])
    f_m, c_m, p_m = loc.core.point_fit(best, p_joint, kin_m, Rr[km], sig[km])
    line = loc._alternatives(f_m, p_m, c_m, kin_m, Rr[km], sig[km])
    # the force's uncertainty at the middle sample: the residual's noise through the point's
    # Jacobian ((A A^T)^-1, A whitened), and the spread of the consistent set's forces
    s_b = int(loc.core.pslot[best])
    A = loc.core.jacobians([s_b], kin_m, d=p_joint, sigma=sig[km])[0]
    ev_cov = np.linalg.pinv(A @ A.T)
    # (where the Jacobian misses a direction, how far the friction cone lets the force go: a
    # 95 % radius there, the larger measure)
    f_noise = math.sqrt(max(float(np.trace(ev_cov)), 0.0)) \
        if np.linalg.matrix_rank(A @ A.T) == 3 else \
        loc._force_extent(li, p_joint, kin_m, sig[km], f_m)
    cons_i = np.flatnonzero(consistent)
    f_cons = loc._scores(idx[cons_i], kin_m, Rr[km], sig[km])[0]
    w_cons = np.exp(-0.5 * chi[cons_i])
    f_spread = math.sqrt(float(np.sum(w_cons * np.sum((f_cons - f_m) ** 2, axis=1))
                               / max(float(w_cons.sum()), 1e-300)))
    force_unc = math.hypot(f_noise, f_spread)
    # a local standard deviation above half the radius: its 2-sigma region reaches beyond it;
    # a force whose 95 % radius exceeds its magnitude is not determined either
    ambiguous = bool(far.any()) or few or len(line) > 0 or spread > 0.5 * loc.ambiguity_radius \
        or not lam > 0 or not force_unc <= float(np.linalg.norm(f_m))
    # the link's confidence: its share of the consistent set's evidence (exp(-chi / 2))
    wcon = np.exp(-0.5 * chi[consistent])
    share = np.bincount(S.link[idx[consistent]], weights=wcon,
                        minlength=len(S.names)) / max(float(wcon.sum()), 1e-300)
    out.settings.setdefault("events", []).append(
        {"start": float(log.t[a]), "end": float(log.t[b - 1]), "link": S.names[li],
         "link_confidence": {S.names[k]: round(float(share[k]), 3)
                             for k in np.argsort(-share) if share[k] >= 1e-3},
         "body": list(loc.bodies[int(loc.core.pslot[best])]), "ambiguous": bool(ambiguous),
         "far_consistent": int(far.sum()), "few_joints": bool(few),
         "line_of_action": int(len(line)),
         "uncertainty": float(stated) if math.isfinite(stated) else None,
         "local_std": 1.0 / math.sqrt(lam) if lam > 0 else None,
         "far_distance": float(dist[far].max()) if far.any() else 0.0,
         "force_uncertainty": force_unc if math.isfinite(force_unc) else None,
         "loaded_joints": int(loaded)})
    if few:
        stated = max(stated, float(loc.core.extent[li]))
    # the force: at the point; where the point is not determined (a consistent set beyond
    # ambiguity_radius), evidence-weighted over the consistent set (its 32 best points)
    # (the estimate's own evidence: the flag's says what the model error may do, the force is
    # the best one under the weights the search used)
    cons_est = chi_est <= loc.ambiguity_cost
    others = np.flatnonzero(cons_est & (np.arange(len(idx)) != ib)) \
        if (cons_est & (dist > loc.ambiguity_radius)).any() else np.zeros(0, int)
    cset = np.concatenate([[ib], others[np.argsort(chi_est[others])][:31]]).astype(int)
    wc = np.exp(-0.5 * chi_est[cset])
    wc /= wc.sum()
    body = int(loc.core.pslot[best])
    p_link = S.in_link_frame(loc.model, np.array([best]), p_joint[None])[0]
    for k in range(a, b):
        kin = loc.core.kinematics(log.q[k])
        f0, c0, p0 = loc.core.point_fit(best, p_joint, kin, residual[k], sig[k - a])
        if out.force_uncertainty is not None:
            out.force_uncertainty[k] = math.hypot(loc._force_extent(
                li, p_joint, kin, sig[k - a], f0), _FORCE_Z * f_spread)
        if len(cset) > 1:
            f = loc._scores(idx[cset], kin, residual[k], sig[k - a])[0]
            f[0] = f0                             # the best point is the refined one
            f0 = wc @ f
        out.link[k] = li
        body_rows[k] = body
        out.point_world[k], out.cost[k] = p0, c0
        out.force[k] = f0
        out.point_link[k] = p_link
        out.uncertainty[k] = stated
        out.ambiguous[k] = ambiguous
    # zero-phase moving average of the force over force_smoothing s (batch: past and future)
    out.force[a:b] = moving_average(out.force[a:b], int(round(force_smoothing / h)) | 1)
