"""Periodic excitation trajectories for friction and base-parameter identification.

A finite Fourier series per joint (Swevers et al. 1997) around the middle of its range, whose
coefficients minimise (L-BFGS-B, exact gradients) the log condition number of ``[Y_base |
sign(qd) | qd | 1]`` plus a clearance penalty (:mod:`.clearance`); each joint rescaled to just
reach its tightest limit, then checked and shrunk towards the middle posture on a dense grid.
The series, the gradient and the clearance rules: docs/friction.md ("Excitation").
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from forceobs.checks import per_joint
from forceobs.errors import ForceobsError, InvalidParameter
from forceobs.friction.law import coulomb_viscous_columns
from forceobs.identification.regressor import (
    condition_number,
    regressor_batch,
    structural_base_columns,
)
from forceobs.model.joints import limited_coordinates

if TYPE_CHECKING:
    from forceobs.io.log import JointLog
    from forceobs.model.robot import Robot


@dataclass
class FourierTrajectory:
    """A periodic joint trajectory from Fourier coefficients.

    Attributes:
        q0: Offsets in rad, (nv,).
        a: Sine coefficients of the velocity in rad/s, (nv, H).
        b: Cosine coefficients of the velocity in rad/s, (nv, H).
        period: Period ``T`` in s.
        joint_names: Names of the joints.
    """

    q0: np.ndarray
    a: np.ndarray
    b: np.ndarray
    period: float
    joint_names: list[str] = field(default_factory=list)

    @property
    def harmonics(self) -> int:
        return self.a.shape[1]

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions (rad), velocities (rad/s), accelerations (rad/s^2) at times ``t``, (N, nv)."""
        t = np.atleast_1d(np.asarray(t, float))
        w = 2 * np.pi / self.period
        wl = w * np.arange(1, self.harmonics + 1)  # (H,)
        s, c = np.sin(t[:, None] * wl), np.cos(t[:, None] * wl)  # (N, H)
        q = self.q0 + s @ (self.a / wl).T - c @ (self.b / wl).T
        v = c @ self.a.T + s @ self.b.T
        acc = -s @ (self.a * wl).T + c @ (self.b * wl).T
        return q, v, acc

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "fourier", "period": self.period, "q0": self.q0.tolist(),
                "a": self.a.tolist(), "b": self.b.tolist(), "joint_names": self.joint_names}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> FourierTrajectory:
        return cls(np.array(d["q0"], float), np.array(d["a"], float), np.array(d["b"], float),
                   float(d["period"]), list(d.get("joint_names", [])))


@dataclass
class Excitation:
    """An optimised excitation trajectory and how well it conditions the regression.

    Attributes:
        trajectory: The Fourier trajectory.
        condition: Condition number of the column-normalised regressor over one period.
        initial_condition: The same before optimisation.
        base_rank: Number of base inertial parameters in the regressor.
        iterations: Optimiser iterations spent.
    """

    trajectory: FourierTrajectory
    condition: float
    initial_condition: float
    base_rank: int
    iterations: int
    clearance: Any = None
    limits_used: dict[str, float] = field(default_factory=dict)
    shrink: float = 1.0
    seconds: float = 0.0

    def summary(self) -> dict[str, Any]:
        """JSON-ready figures of the design (condition, clearance, limits used)."""
        out: dict[str, Any] = {"condition": self.condition,
                               "initial_condition": self.initial_condition,
                               "base_rank": self.base_rank, "iterations": self.iterations,
                               "shrink": self.shrink, "limits_used": self.limits_used,
                               "seconds": self.seconds}
        c = self.clearance
        if c is not None:
            out["clearance"] = {"self_min_m": c.self_min, "self_pair": list(c.self_pair),
                                "floor_min_m": c.floor_min, "floor_geometry": c.floor_geometry}
        return out


def _limits(robot: Robot, margin: float, a_max: float | np.ndarray):
    lo, hi = robot.lower_limits, robot.upper_limits
    finite = limited_coordinates(robot.model)
    lo = np.where(finite, lo, -np.pi)
    hi = np.where(finite, hi, np.pi)
    center = 0.5 * (lo + hi)
    half = margin * 0.5 * (hi - lo)
    vlim = robot.velocity_limits
    vlim = np.where(np.isfinite(vlim) & (vlim > 0), vlim, 2.0) * margin
    alim = per_joint("a_max", a_max, robot.nv, bound="> 0", unit="rad/s^2")
    return center, half, vlim, alim


def _scaled(traj: FourierTrajectory, center, half, vlim, alim, t_check) -> FourierTrajectory:
    """Rescale each joint so that its tightest limit is just reached."""
    q, v, acc = traj.sample(t_check)
    dq = np.abs(q - center).max(0)
    s = np.min(np.stack([half / np.maximum(dq, 1e-12), vlim / np.maximum(np.abs(v).max(0), 1e-12),
                         alim / np.maximum(np.abs(acc).max(0), 1e-12)]), axis=0) * (1 - 1e-3)
    return FourierTrajectory(center.copy(), traj.a * s[:, None], traj.b * s[:, None],
                             traj.period, traj.joint_names)


class _Design:
    """The optimisation problem of :func:`design_excitation`: cost and exact gradient."""

    def __init__(self, robot: Robot, period: float, harmonics: int, samples: int,
                 margin: float, a_max: float | np.ndarray, offset: bool, clearance: Any,
                 distance: float, weight: float) -> None:
        self.robot, self.nv, self.H = robot, robot.nv, harmonics
        self.period, self.offset = period, offset
        self.center, self.half, self.vlim, self.alim = _limits(robot, margin, a_max)
        self.base = structural_base_columns(robot)
        self.t = np.arange(samples) * period / samples
        # dense enough that the peaks between check points exceed the limits by < 1e-3 (relative)
        self.t_check = np.linspace(0, period, max(8 * samples, 256 * harmonics), endpoint=False)
        self.B = self._basis(self.t)            # (3, N, 2H): q, v, a rows per coefficient
        self.Bc = self._basis(self.t_check)
        self.clearance, self.d_safe, self.weight = clearance, distance, weight
        # clearance is penalised at twice the condition's samples, plus the times where the
        # dense check of an earlier round found the trajectory too close
        self.set_penalty_times(np.arange(2 * samples) * period / (2 * samples))
        self.model = robot.model
        self.data = robot.model.createData()
        self.nb = 10 * (robot.model.njoints - 1)
        self.evaluations = 0

    def set_penalty_times(self, t: np.ndarray) -> None:
        self.t_pen = np.sort(np.asarray(t, float))
        self.Bp = self._basis(self.t_pen)

    def _basis(self, t: np.ndarray) -> np.ndarray:
        w = 2 * np.pi / self.period
        wl = w * np.arange(1, self.H + 1)
        s, c = np.sin(t[:, None] * wl), np.cos(t[:, None] * wl)
        return np.stack([np.hstack([s / wl, -c / wl]), np.hstack([c, s]),
                         np.hstack([-s * wl, c * wl])])

    # ------------------------------------------------------------------ trajectory
    def scaled(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, list]:
        """Per-joint scale (nv,), the raw coefficients (nv, 2H) and the active limits."""
        X = np.concatenate(x.reshape(2, self.nv, self.H), axis=1)       # (nv, 2H): a | b
        raw = np.einsum("knc,jc->knj", self.Bc, X)                     # (3, Nc, nv)
        peak = np.abs(raw).max(axis=1)                                  # (3, nv)
        lim = np.stack([self.half, self.vlim, self.alim])
        ratio = lim / np.maximum(peak, 1e-12)
        kind = np.argmin(ratio, axis=0)
        scale = ratio[kind, np.arange(self.nv)] * (1 - 1e-3)
        active = []
        for j, k in enumerate(kind):
            i = int(np.argmax(np.abs(raw[k, :, j])))
            active.append((int(k), i, float(np.sign(raw[k, i, j])), float(peak[k, j]),
                           float(lim[k, j])))
        return scale, X, active

    def trajectory(self, x: np.ndarray) -> FourierTrajectory:
        scale, X, _ = self.scaled(x)
        a, b = X[:, :self.H] * scale[:, None], X[:, self.H:] * scale[:, None]
        return FourierTrajectory(self.center.copy(), a, b, self.period, self.robot.dof_names)

    # ------------------------------------------------------------------ cost pieces
    def regressor_matrix(self, q: np.ndarray, v: np.ndarray, acc: np.ndarray) -> np.ndarray:
        """``A (N nv, p)``: base regressor and friction columns, rows (sample, joint)."""
        n, nv = len(q), self.nv
        Y = regressor_batch(self.robot, q, v, acc)[:, :, self.base.index]
        F = coulomb_viscous_columns(v, 0.0, self.offset)
        return np.concatenate([Y, F], axis=2).reshape(n * nv, -1)

    @staticmethod
    def log_condition(A: np.ndarray) -> tuple[float, np.ndarray | None]:
        """``log cond`` of the column-normalised ``A`` and its gradient wrt ``A``."""
        norms = np.linalg.norm(A, axis=0)
        if (norms == 0).any():
            return 50.0, None
        An = A / norms
        lam, E = np.linalg.eigh(An.T @ An)
        if not lam[0] > 1e-14 * lam[-1]:
            return 50.0, None
        grad = np.zeros_like(A)
        for idx, sign in ((-1, 0.5), (0, -0.5)):
            e = E[:, idx]
            y = e / norms
            Ay = A @ y
            w = -2.0 * (A.T @ Ay) * e / norms ** 3
            grad += sign / lam[idx] * (2.0 * np.outer(Ay, y) + A * w)
        return 0.5 * float(np.log(lam[-1] / lam[0])), grad

    def regressor_sensitivity(self, q: np.ndarray, v: np.ndarray, acc: np.ndarray,
                              G: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``d <G, Y_base(q, v, a)> / d(q, v, a)`` at one sample, each (nv,).

        ``G (nv, n_base)``: the cost's gradient wrt that sample's base regressor rows.
        """
        nv, nb = self.nv, self.nb
        inert = self.base.index < nb                    # rigid-body columns
        cols = self.base.index[inert]
        arm = self.base.index[~inert] - nb              # armature columns: tau_j = I_a,j a_j
        z = np.zeros(nv)
        hq, hv = 1e-6, 1.0
        reg = pin.computeJointTorqueRegressor
        m, d = self.model, self.data
        Ys = np.empty((5 * nv + 1, nv, len(cols)))
        Ys[0] = reg(m, d, q, z, z)[:, cols]
        for k in range(nv):
            e = np.zeros(nv)
            e[k] = 1.0
            Ys[1 + k] = reg(m, d, q, z, e)[:, cols]                       # linear in a
            Ys[1 + nv + k] = reg(m, d, q, v + hv * e, z)[:, cols]         # quadratic in v
            Ys[1 + 2 * nv + k] = reg(m, d, q, v - hv * e, z)[:, cols]
            Ys[1 + 3 * nv + k] = reg(m, d, q + hq * e, v, acc)[:, cols]
            Ys[1 + 4 * nv + k] = reg(m, d, q - hq * e, v, acc)[:, cols]
        c = np.tensordot(Ys, G[:, inert], axes=([1, 2], [0, 1]))
        ga = c[1:1 + nv] - c[0]
        gv = (c[1 + nv:1 + 2 * nv] - c[1 + 2 * nv:1 + 3 * nv]) / (2 * hv)
        gq = (c[1 + 3 * nv:1 + 4 * nv] - c[1 + 4 * nv:]) / (2 * hq)
        Garm = G[:, ~inert]
        for col, j in enumerate(arm):
            ga[j] += Garm[j, col]
        return gq, gv, ga

    def penalty(self, q: np.ndarray) -> float:
        """Clearance penalty of one configuration: sum of squared shortfalls below d_safe."""
        d = self.clearance.distances(q)
        short = np.maximum(self.d_safe - d, 0.0) / self.d_safe
        return self.weight * float(np.sum(short ** 2))

    def value_and_grad(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        self.evaluations += 1
        scale, X, active = self.scaled(x)
        raw = np.einsum("knc,jc->knj", self.B, X)                      # (3, N, nv)
        q = self.center + raw[0] * scale
        v, acc = raw[1] * scale, raw[2] * scale
        n, nv = len(q), self.nv
        A = self.regressor_matrix(q, v, acc)
        value, gA = self.log_condition(A)
        gq, gv, ga = np.zeros((n, nv)), np.zeros((n, nv)), np.zeros((n, nv))
        if gA is not None:
            gA = gA.reshape(n, nv, -1)
            nbase = self.base.rank
            nc = 3 if self.offset else 2
            gv += gA[:, np.arange(nv), nbase + np.arange(nv) * nc + 1]     # the qd columns
            for i in range(n):
                a_, b_, c_ = self.regressor_sensitivity(q[i], v[i], acc[i], gA[i, :, :nbase])
                gq[i] += a_
                gv[i] += b_
                ga[i] += c_
        # chain rule to the coefficients through the rescaling
        G = np.stack([gq, gv, ga])                                       # (3, N, nv)
        direct = np.einsum("knj,knc->jc", G, self.B) * scale[:, None]     # (nv, 2H)
        through = np.einsum("knj,knj->j", G, raw)                         # d cost / d scale_j
        if self.clearance is not None:
            rawp = np.einsum("nc,jc->nj", self.Bp[0], X)                  # deviations (Np, nv)
            qp = self.center + rawp * scale
            gp = np.zeros_like(qp)
            h, npen = 1e-5, len(qp)
            for i in range(npen):
                d = self.clearance.distances(qp[i])
                if (d > self.d_safe + 1e-4).all():      # no penalty within the step either
                    continue
                value += self.weight * float(np.sum((np.maximum(self.d_safe - d, 0.0)
                                                     / self.d_safe) ** 2)) / npen
                for k in range(nv):
                    e = np.zeros(nv)
                    e[k] = h
                    gp[i, k] = (self.penalty(qp[i] + e) - self.penalty(qp[i] - e)) / (2 * h * npen)
            direct += (gp.T @ self.Bp[0]) * scale[:, None]
            through += np.einsum("nj,nj->j", gp, rawp)
        grad = direct.copy()
        for j, (k, i, sgn, m, L) in enumerate(active):
            ds = -(1 - 1e-3) * L / m ** 2 * sgn * self.Bc[k, i]           # d scale_j / d X_j
            grad[j] += through[j] * ds
        g = np.stack([grad[:, :self.H], grad[:, self.H:]]).ravel()
        return value, g

    def condition(self, traj: FourierTrajectory) -> float:
        q, v, acc = traj.sample(self.t)
        return condition_number(self.regressor_matrix(q, v, acc))


def _shrunk(traj: FourierTrajectory, alpha: float) -> FourierTrajectory:
    return FourierTrajectory(traj.q0.copy(), traj.a * alpha, traj.b * alpha, traj.period,
                             traj.joint_names)


def design_excitation(robot: Robot, *, period: float = 10.0, harmonics: int = 5,
                      samples: int = 100, margin: float = 0.9, a_max: float | np.ndarray = 8.0,
                      offset: bool = True, maxiter: int = 60, seed: int = 0,
                      floor: float | None = 0.0, self_collision: bool = True,
                      clearance: float = 0.03, progress: bool = False) -> Excitation:
    """Optimise a Fourier excitation trajectory for friction and base-parameter identification.

    Args:
        robot: The robot (limits from its URDF).
        period: Period in s; ``harmonics`` per joint; ``samples`` per period in the cost.
        margin: Fraction of the position half range and velocity limits to use.
        a_max: Acceleration limit in rad/s^2 (scalar or per joint).
        offset: Include the constant-offset friction columns.
        maxiter: L-BFGS-B iterations (0 keeps the seeded random start).
        floor: Height in m (world z) of the floor plane to keep clear of; 0 is the base's mounting
            plane; ``None``: no floor.
        self_collision: Keep the links apart (the robot's collision geometry).
        clearance: Smallest distance in m to keep to the floor and between links.

    Raises:
        InvalidParameter: A setting out of range.
        ForceobsError: The middle posture itself is closer than ``clearance`` to the floor.
    """
    import time

    from scipy.optimize import minimize

    t_start = time.perf_counter()
    if not (np.isfinite(period) and period > 0):
        raise InvalidParameter("period", period, "must be a positive duration in s")
    if harmonics < 1:
        raise InvalidParameter("harmonics", harmonics, "must be >= 1")
    if not 0 < margin <= 1:
        raise InvalidParameter("margin", margin, "must be in (0, 1]")
    if samples < 10:
        raise InvalidParameter("samples", samples, "use at least 10 samples per period")
    if not (np.isfinite(clearance) and clearance > 0):
        raise InvalidParameter("clearance", clearance, "give a distance > 0 in m, e.g. 0.03")
    if robot.nq != robot.nv:
        raise InvalidParameter("robot", robot.name, "excitation needs one coordinate per DoF")
    check = None
    if floor is not None or self_collision:
        from forceobs.identification.clearance import Clearance

        check = Clearance(robot, floor=0.0 if floor is None else floor,
                          self_pairs=self_collision, with_floor=floor is not None)
    prob = _Design(robot, period, harmonics, samples, margin, a_max, offset, check,
                   2.0 * clearance, 10.0)
    if check is not None:
        check.drop_pairs_closer_than(prob.center, clearance)
        rep = check.report(prob.center[None])
        if rep.floor_min < clearance:
            raise ForceobsError(
                f"the middle posture of {robot.name}'s joint ranges is {rep.floor_min:.3f} m "
                f"from the floor at z = {floor} m ({rep.floor_geometry}); lower --floor or give "
                "a robot whose mid-range posture stands clear of it")
    rng = np.random.default_rng(seed)
    x0 = (rng.normal(size=(2, robot.nv, harmonics)) / np.arange(1, harmonics + 1)).ravel()
    c0 = prob.condition(prob.trajectory(x0))
    x, it = x0, 0
    if maxiter > 0:
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=maxiter, desc="excite", unit="it", file=sys.stderr, leave=False)

        def step(_xk: np.ndarray) -> None:
            if bar is not None:
                bar.update(1)
        res = minimize(prob.value_and_grad, x0, jac=True, method="L-BFGS-B", callback=step,
                       options={"maxiter": maxiter})
        if res.fun < prob.value_and_grad(x0)[0]:
            x = res.x
        it = int(res.nit)
        # up to three rounds more: where the dense check finds the trajectory closer than the
        # clearance (between the penalised samples), penalise there too, harder, and go on
        for _ in range(3):
            if check is None:
                break
            q, _, _ = prob.trajectory(x).sample(prob.t_check)
            D = np.array([check.distances(qk) for qk in q])
            close = D.min(axis=1) < clearance
            if not close.any():
                break
            prob.set_penalty_times(np.concatenate([prob.t_pen, prob.t_check[close]]))
            prob.weight *= 4.0
            if bar is not None:             # a round more: its iterations join the bar
                bar.total += max(10, maxiter // 3)
                bar.set_postfix_str("clearing the links")
            res = minimize(prob.value_and_grad, x, jac=True, method="L-BFGS-B", callback=step,
                           options={"maxiter": max(10, maxiter // 3)})
            x, it = res.x, it + int(res.nit)
        if bar is not None:             # converged early: the bar ends full, not at 78 %
            bar.update(max(0, bar.total - bar.n))
            bar.close()
    traj = prob.trajectory(x)
    alpha, report = 1.0, None
    if check is not None:
        traj, alpha, report = _keep_clear(traj, prob, check, clearance)
    used = _limits_used(traj, prob)
    return Excitation(traj, prob.condition(traj), c0, prob.base.rank, it, report, used, alpha,
                      time.perf_counter() - t_start)


def _keep_clear(traj: FourierTrajectory, prob: _Design, check: Any, clearance: float
                ) -> tuple[FourierTrajectory, float, Any]:
    """Check the trajectory on a dense grid (>= 4x the design's, <= 2 ms); shrink it towards the
    middle posture until its clearance is at least ``clearance`` (bisection on the amplitude)."""
    # at least 4x the design's check grid and every 2 ms (a 1 m lever at 2 rad/s moves 4 mm)
    n = max(4 * len(prob.t_check), int(math.ceil(prob.period / 2e-3)))
    t = np.linspace(0.0, prob.period, n, endpoint=False)

    def worst(alpha: float):
        q, _, _ = _shrunk(traj, alpha).sample(t)
        rep = check.report(q)
        return min(rep.self_min, rep.floor_min), rep

    d, rep = worst(1.0)
    if d >= clearance:
        return traj, 1.0, rep
    lo, hi = 0.0, 1.0                        # lo: clear (the middle posture was checked)
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        d, _ = worst(mid)
        lo, hi = (mid, hi) if d >= clearance else (lo, mid)
    d, rep = worst(lo)
    return _shrunk(traj, lo), lo, rep


def _limits_used(traj: FourierTrajectory, prob: _Design) -> dict[str, float]:
    """Largest fraction of the position, velocity and acceleration limits on the dense grid."""
    q, v, acc = traj.sample(prob.t_check)
    used = {"position": float((np.abs(q - prob.center) / prob.half).max()),
            "velocity": float((np.abs(v) / prob.vlim).max()),
            "acceleration": float((np.abs(acc) / prob.alim).max())}
    if max(used.values()) > 1.0 + 1e-9:
        raise ForceobsError(f"internal: the excitation exceeds its limits ({used}); report this")
    if not all(math.isfinite(u) for u in used.values()):
        raise ForceobsError("internal: the excitation is not finite; report this")
    return used


def excitation_log(robot: Robot, traj: FourierTrajectory, duration: float, dt: float,
                   friction: Any = None) -> JointLog:
    """The reference as a :class:`~forceobs.JointLog` (``tau`` = rigid-body + friction feedforward).

    ``friction`` is ``None`` (no friction feedforward), ``"robot"`` (the robot's default), a
    preset name, a JSON path or a model.

    The log's ``settings["trajectory"]`` holds the Fourier coefficients so that the simulator can
    regenerate ``q_ref, v_ref, a_ref`` exactly.
    """
    from forceobs.friction.presets import load_friction
    from forceobs.io.log import JointLog

    if not (np.isfinite(duration) and duration > 0 and np.isfinite(dt) and 0 < dt < duration):
        raise InvalidParameter("duration/dt", (duration, dt), "need 0 < dt < duration (s)")
    t = np.arange(int(round(duration / dt)) + 1) * dt
    q, v, acc = traj.sample(t)
    tau = robot.dynamics.rnea_batch(q, v, acc)
    fr = robot.friction if friction == "robot" else load_friction(friction, robot)
    if fr is not None:
        tau = tau + fr.torque(v)
    return JointLog(t, q, v, tau, joint_names=robot.dof_names,
                    settings={"robot": robot.name, "trajectory": traj.to_dict(), "dt": dt,
                              "friction": fr.to_dict() if fr is not None else None,
                              "kind": "excitation reference"})
