"""Which pushes the log determines: decided from the truth with MuJoCo's Jacobians and this
module's own least squares, sharing nothing with forceobs's estimators.

The noise is the log's. The external joint torque averaged over a window of ``w`` s is, at best,
``(p(t + w/2) - p(t - w/2)) / w`` minus the model's torques, with ``p = M v``: white velocity
noise ``v_std`` gives it a standard deviation ``sqrt(2) |M_j| v_std / w`` on joint j (``|M_j|``
the norm of row j of the mass matrix), white torque noise ``tau_std / sqrt(w rate)``. Windows
of ``w`` cover the hold of the push, each an independent measurement ``tau_k = J_p(q_k)^T f_k``
of the point p (fixed on its link) and a force ``f_k`` free per window. A joint that static
friction holds during a window (``Run.stuck``, the plant's own friction state) measures nothing
there: its friction is anything in +-Fc, so its equation has zero weight in that window.

- **Point and force, locally**: the Fisher information of the point's two tangential
  coordinates and the forces gives their Cramer-Rao standard deviations. They are *determined*
  when an efficient estimator's error on this push stays within the 95th-percentile targets
  (point 1 cm, force 5 %): the point's largest std <= 1 cm / 2.45 (95 % of a 2-D Gaussian
  error's norms lie within 2.45 sigma), the force's relative std per window <= 5 % / 1.54 (the
  median of a 3-D Gaussian error's norm is 1.54 sigma), median over the windows. They are *fine*
  when the median targets (2 mm, 1 %) are within reach: std <= 2 mm / 1.18 (the 2-D median) and
  <= 1 % / 1.54.
- **Rivals**: a surface point (sampled from every link's collision surface, where a probe can
  touch it over the hold: :class:`~plant.model.Exposure`) with a push inside
  its own friction cone per window whose torques differ from the truth's by a Mahalanobis
  distance ``d`` over the hold with ``d < 2 z_0.99`` (a likelihood-ratio test between the two
  would err more than 1 % of the time) cannot be told apart. A rival on another rigid body makes
  the push not isolable; one more than 1 cm (the point's 95th-percentile target) from the
  truth makes it not observable.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import mujoco
import numpy as np
from scipy.optimize import minimize, nnls
from scipy.stats import norm

from .model import Plant, tangent_pair
from .run import PushSpec, Run, Sensors

#: Mahalanobis distance under which two explanations cannot be told apart (1 % error).
SEPARATION = 2.0 * float(norm.ppf(0.99))
POINT_STD = 1e-2 / 2.45
FORCE_STD = 0.05 / 1.54
POINT_STD_FINE = 2e-3 / 1.18
FORCE_STD_FINE = 0.01 / 1.54
RIVAL_DISTANCE = 0.01
WINDOW = 0.01


@dataclass
class Verdict:
    """The truth's view of one push."""

    point_std: float          # m, largest Cramer-Rao std of the point
    force_std: float          # relative, median over the windows
    rival_distance: float     # Mahalanobis distance of the best rival > 1 cm away (inf: none)
    rival_body: str           # that rival's body
    other_body_distance: float  # ... of the best rival on another rigid body
    isolable: bool
    observable: bool
    reason: str               # why not observable ("" when it is)
    fine: bool                # observable, and the median targets within the noise's reach


@dataclass
class Candidates:
    """Surface points of every link: body index, point and outward normal in the link frame."""

    body: np.ndarray
    point: np.ndarray
    normal: np.ndarray
    names: list[str]


def surface_candidates(plant: Plant, spacing: float, seed: int) -> Candidates:
    """Points drawn by area from each link's collision surface, one per ``spacing``^2 of it."""
    rng = np.random.default_rng(seed)
    bodies, points, normals = [], [], []
    for i, name in enumerate(plant.bodies):
        mesh = plant.surfaces[name]
        n = max(20, int(mesh.area / spacing ** 2))
        areas = mesh.area_faces
        faces = rng.choice(len(areas), size=n, p=areas / areas.sum())
        a, b = rng.uniform(size=(2, n))
        flip = a + b > 1
        a[flip], b[flip] = 1 - a[flip], 1 - b[flip]
        tri = mesh.vertices[mesh.faces[faces]]
        points.append(tri[:, 0] + a[:, None] * (tri[:, 1] - tri[:, 0])
                      + b[:, None] * (tri[:, 2] - tri[:, 0]))
        normals.append(mesh.face_normals[faces])
        bodies.append(np.full(n, i))
    return Candidates(np.concatenate(bodies), np.concatenate(points), np.concatenate(normals),
                      list(plant.bodies))


def _cone_edges(normal: np.ndarray, mu: float, n_edges: int = 8) -> np.ndarray:
    """(n_edges, 3) unit generators of the friction pyramid around -normal (inscribed)."""
    t1, t2 = tangent_pair(normal)
    ang = 2 * np.pi * np.arange(n_edges) / n_edges
    e = -normal[None] + mu * (np.cos(ang)[:, None] * t1 + np.sin(ang)[:, None] * t2)
    return e / np.linalg.norm(e, axis=1, keepdims=True)


class Judge:
    """The verdict for pushes of one plant (MuJoCo kinematics on its own MjData)."""

    def __init__(self, plant: Plant, sensors: Sensors, rate: float, *, mu: float = 0.5,
                 spacing: float = 0.007, seed: int = 987):
        self.plant, self.sensors, self.rate, self.mu = plant, sensors, rate, mu
        self.m = plant.model
        self.d = mujoco.MjData(self.m)
        self.cand = surface_candidates(plant, spacing, seed)
        self.cand_root = np.array([plant.rigid[n] for n in self.cand.names])[self.cand.body]

    def _state(self, q: np.ndarray) -> None:
        self.d.qpos[:] = q
        mujoco.mj_kinematics(self.m, self.d)
        mujoco.mj_comPos(self.m, self.d)

    def _point_jac(self, body: str, p_link: np.ndarray) -> np.ndarray:
        """(3, nv) translational Jacobian of a point fixed on ``body`` (link frame coords)."""
        bid = self.plant.body_id(body)
        pw = self.d.xpos[bid] + self.d.xmat[bid].reshape(3, 3) @ p_link
        jac = np.zeros((3, self.m.nv))
        mujoco.mj_jac(self.m, self.d, jac, None, pw, bid)
        return jac

    def sigma(self, q: np.ndarray) -> np.ndarray:
        """(nv,) std in N m of a window-average external torque estimated from the log."""
        self.d.qpos[:] = q
        mujoco.mj_forward(self.m, self.d)
        mass = np.zeros((self.m.nv, self.m.nv))
        mujoco.mj_fullM(self.m, self.d, mass)
        s = self.sensors
        return np.hypot(np.sqrt(2.0) * np.linalg.norm(mass, axis=1) * s.v_std / WINDOW,
                        s.tau_std / np.sqrt(WINDOW * self.rate))

    def windows(self, run: Run, push: PushSpec) -> np.ndarray:
        """Sample indices of the window centres over the push's hold (full force)."""
        t0 = push.start + push.rise + WINDOW / 2
        t1 = push.start + push.duration - push.rise - WINDOW / 2
        centres = np.arange(t0, t1 + 1e-9, WINDOW)
        return np.clip(np.round(centres * self.rate).astype(int), 0, len(run.t) - 1)

    def judge(self, run: Run, i: int) -> Verdict:
        push = run.pushes[i]
        ks = self.windows(run, push)
        p_link = np.asarray(push.point)
        n_link = np.asarray(push.normal)
        f_link = np.asarray(push.force)
        tangents = np.stack(tangent_pair(n_link))
        h = 1e-4
        f_ss = np.zeros((2, 2))
        blocks = []
        taus, ws = [], []
        rels = []
        bid = self.plant.body_id(push.body)
        half = int(round(WINDOW * self.rate / 2))
        for k in ks:
            q = run.q_true[k]
            sig = self.sigma(q)
            # a joint that static friction holds in the window says nothing of the push (its
            # friction takes any value in +-Fc): its equation counts zero there
            void = np.zeros(self.m.nv, bool) if run.stuck is None else \
                run.stuck[max(k - half, 0):k + half + 1].any(axis=0)
            self._state(q)
            rot = self.d.xmat[bid].reshape(3, 3)
            f = rot @ f_link
            jac = self._point_jac(push.body, p_link)
            bmat = np.stack([(self._point_jac(push.body, p_link + h * tg) - jac).T @ f / h
                             for tg in tangents], axis=1)            # (nv, 2)
            w = np.where(void, 0.0, 1.0 / sig ** 2)
            taus.append(jac.T @ f)
            ws.append(w)
            jwj = (jac * w) @ jac.T
            jwb = (jac * w) @ bmat
            if np.linalg.cond(jwj) > 1e12:          # the force is not determined in this window
                rels.append(np.inf)
                continue
            f_ss += bmat.T @ (w[:, None] * bmat) - jwb.T @ np.linalg.solve(jwj, jwb)
            blocks.append((jwj, jwb, float(np.linalg.norm(f))))
        if blocks and np.linalg.cond(f_ss) < 1e12:
            cov_s = np.linalg.inv(f_ss)
            point_std = float(np.sqrt(max(np.linalg.eigvalsh(cov_s).max(), 0.0)))
            for jwj, jwb, fn in blocks:
                inv = np.linalg.inv(jwj)
                g = inv @ jwb
                rels.append(np.sqrt(np.trace(inv + g @ cov_s @ g.T)) / fn)
            force_std = float(np.median(rels))
        else:
            point_std = force_std = np.inf
        far, far_body, other = self._rivals(run, ks, push, np.array(taus), np.array(ws))
        isolable = other >= SEPARATION
        reasons = []
        if not isolable:
            reasons.append("rival on another body")
        elif far < SEPARATION:
            reasons.append("rival > 1 cm")
        if point_std > POINT_STD:
            reasons.append("point std")
        if force_std > FORCE_STD:
            reasons.append("force std")
        fine = not reasons and point_std <= POINT_STD_FINE and force_std <= FORCE_STD_FINE
        return Verdict(point_std, force_std, far, far_body, other, isolable, not reasons,
                       ", ".join(reasons), fine)

    def _rivals(self, run: Run, ks: np.ndarray, push: PushSpec, taus: np.ndarray,
                ws: np.ndarray) -> tuple[float, str, float]:
        """Mahalanobis distances of the best rival > 1 cm away and on another rigid body."""
        c = self.cand
        nc = len(c.body)
        nv = self.m.nv
        bid_true = self.plant.body_id(push.body)
        root_true = self.plant.rigid[push.body]
        misfit = np.zeros(nc)
        dist = None
        # a rival is a point a probe could touch over the hold (first, middle, last window)
        hidden = np.zeros(nc, bool)
        exposure = self.plant.exposure()
        looks = {0, len(ks) // 2, len(ks) - 1}
        poses: list[SimpleNamespace] = []          # the looks' xpos, xmat (exposure)
        frames: list[list[tuple]] = []             # per window, per body: x, rot, jp, jr
        for idx, k in enumerate(ks):
            self._state(run.q_true[k])
            if idx in looks:
                poses.append(SimpleNamespace(xpos=self.d.xpos.copy(), xmat=self.d.xmat.copy()))
                for bi, name in enumerate(c.names):
                    sel = c.body == bi
                    hidden[sel] |= exposure.hidden(self.d, self.plant.body_id(name),
                                                   c.point[sel], c.normal[sel])
            jac_all = np.empty((nc, 3, nv))
            pw_all = np.empty((nc, 3))
            frames.append([])
            for bi, name in enumerate(c.names):
                sel = c.body == bi
                b = self.plant.body_id(name)
                rot = self.d.xmat[b].reshape(3, 3).copy()
                x = self.d.xpos[b].copy()
                jp, jr = np.zeros((3, nv)), np.zeros((3, nv))
                mujoco.mj_jac(self.m, self.d, jp, jr, x, b)
                frames[-1].append((x, rot, jp, jr))
                r = c.point[sel] @ rot.T            # from the body origin, world axes
                pw_all[sel] = x + r
                # v_p = v_x + w x r  ->  J_p = J_x - [r]x J_r
                jac_all[sel] = jp[None] - np.cross(r[:, :, None], jr[None], axis=1)
            if dist is None:
                rot_t = self.d.xmat[bid_true].reshape(3, 3)
                p_true = self.d.xpos[bid_true] + rot_t @ np.asarray(push.point)
                dist = np.linalg.norm(pw_all - p_true, axis=1)
            sw = np.sqrt(ws[idx])
            a = np.transpose(jac_all, (0, 2, 1)) * sw[None, :, None]   # (nc, nv, 3)
            b = taus[idx] * sw
            ata = np.einsum("cij,cik->cjk", a, a)
            atb = np.einsum("cij,i->cj", a, b)
            sol = np.linalg.solve(ata + 1e-12 * np.eye(3), atb[..., None])[..., 0]
            misfit += b @ b - np.einsum("cj,cj->c", atb, sol)
        thr = SEPARATION ** 2
        # unconstrained misfits are lower bounds; the cone-constrained one for those that pass
        far = (dist > RIVAL_DISTANCE) & ~hidden
        other = (self.cand_root != root_true) & ~hidden
        best = {"far": np.inf, "other": np.inf}
        best_body = ""
        order = np.argsort(misfit)
        for ci in order:
            if misfit[ci] >= thr:
                break
            if not (far[ci] or other[ci]):
                continue
            if best["far"] < thr and (best["other"] < thr or not other[ci]):
                continue          # the verdict is settled for this kind of rival
            total = self._cone_misfit(int(c.body[ci]), c.point[ci], c.normal[ci], frames, taus,
                                      ws, stop=thr)
            if far[ci] and total < best["far"]:
                best["far"] = total
                best_body = c.names[c.body[ci]]
            if other[ci]:
                best["other"] = min(best["other"], total)
            if best["far"] < thr and best["other"] < thr:
                break
        # the grid's best rivals moved along their surface to their least misfit (a narrow
        # valley between the samples: the estimator searches the surface continuously too)
        for kind, mask in (("other", other), ("far", far)):
            if best[kind] < thr:
                continue
            for ci in np.flatnonzero(mask)[np.argsort(misfit[mask])][:3]:
                total, pw = self._refine_rival(int(c.body[ci]), c.point[ci], c.normal[ci],
                                               frames, taus, ws, poses)
                if kind == "far" and np.linalg.norm(pw - p_true) <= RIVAL_DISTANCE:
                    continue
                if total < best[kind]:
                    best[kind] = total
                    if kind == "far":
                        best_body = c.names[c.body[ci]]
        return float(np.sqrt(best["far"])), best_body, float(np.sqrt(best["other"]))

    def _cone_misfit(self, bi: int, p: np.ndarray, n: np.ndarray, frames: list, taus: np.ndarray,
                     ws: np.ndarray, stop: float = np.inf) -> float:
        """The Mahalanobis misfit (squared) over the windows of a push at ``p`` on candidate
        body ``bi`` (link frame, outward normal ``n``) inside its cone, by NNLS per window
        (summed until it reaches ``stop``)."""
        total = 0.0
        for idx, fr in enumerate(frames):
            x, rot, jp, jr = fr[bi]
            r = rot @ p
            jac = jp - np.cross(r[:, None], jr, axis=0)
            edges = _cone_edges(rot @ n, self.mu)
            sw = np.sqrt(ws[idx])
            _, res = nnls((jac.T @ edges.T) * sw[:, None], taus[idx] * sw)
            total += res * res
            if total >= stop:
                break
        return total

    def _refine_rival(self, bi: int, p0: np.ndarray, n0: np.ndarray, frames: list,
                      taus: np.ndarray, ws: np.ndarray, poses: list) -> tuple[float, np.ndarray]:
        """A rival candidate moved within 15 mm over its link's surface (Nelder-Mead on two
        tangent coordinates, each trial put back on the surface) to its least cone misfit,
        among points a probe can touch at the looks; the misfit and the world point at the
        first window."""
        name = self.cand.names[bi]
        mesh = self.plant.surfaces[name]
        body = self.plant.body_id(name)
        t1, t2 = tangent_pair(n0)
        exposure = self.plant.exposure()

        def place(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            pts, _, tri = mesh.nearest.on_surface((p0 + u[0] * t1 + u[1] * t2)[None])
            return pts[0], np.asarray(mesh.face_normals[tri[0]])

        def cost(u: np.ndarray) -> float:
            if np.hypot(*u) > 0.015:
                return np.inf
            p, n = place(u)
            if any(exposure.hidden(d, body, p[None], n[None])[0] for d in poses):
                return np.inf
            return self._cone_misfit(bi, p, n, frames, taus, ws)

        res = minimize(cost, np.zeros(2), method="Nelder-Mead",
                       options={"initial_simplex": [[0, 0], [0.003, 0], [0, 0.003]],
                                "xatol": 2e-4, "fatol": 0.05, "maxfev": 80})
        p, _ = place(res.x)
        x, rot = frames[0][bi][:2]
        return float(res.fun), x + rot @ p
