"""Periodic excitation trajectories for friction and base-parameter identification.

Each joint follows a finite Fourier series (Swevers et al. 1997) with fundamental ``w = 2 pi / T``:

    q_j(t) = q0_j + sum_l [ a_jl / (w l) sin(w l t) - b_jl / (w l) cos(w l t) ]
    qd_j   =        sum_l [ a_jl cos(w l t) + b_jl sin(w l t) ]
    qdd_j  =        sum_l [ -a_jl w l sin(w l t) + b_jl w l cos(w l t) ]

``q0`` is the middle of the joint range; the coefficients are optimised (SciPy L-BFGS-B) to minimise
the condition number of the column-normalised regressor ``[Y_base | sign(qd) | qd | 1]`` over one
period. Limits are met by construction: after every step each joint's series is rescaled so that
the tightest of position (``margin`` of the half range), velocity and acceleration limits is just
reached. Collisions (with itself or the environment) are not checked.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.optimize import minimize

from ..errors import InvalidParameter
from .regressor import condition_number, regressor_batch, structural_base_columns

if TYPE_CHECKING:
    from ..log import JointLog
    from ..robot import Robot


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


def _limits(robot: Robot, margin: float, a_max: float | np.ndarray):
    lo, hi = robot.lower_limits, robot.upper_limits
    finite = np.isfinite(lo) & np.isfinite(hi) & (hi - lo < 1e3)
    lo = np.where(finite, lo, -np.pi)
    hi = np.where(finite, hi, np.pi)
    center = 0.5 * (lo + hi)
    half = margin * 0.5 * (hi - lo)
    vlim = robot.velocity_limits
    vlim = np.where(np.isfinite(vlim) & (vlim > 0), vlim, 2.0) * margin
    alim = np.broadcast_to(np.asarray(a_max, float), (robot.nv,)).astype(float)
    return center, half, vlim, alim


def _scaled(traj: FourierTrajectory, center, half, vlim, alim, t_check) -> FourierTrajectory:
    """Rescale each joint so that its tightest limit is just reached."""
    q, v, acc = traj.sample(t_check)
    dq = np.abs(q - center).max(0)
    s = np.min(np.stack([half / np.maximum(dq, 1e-12), vlim / np.maximum(np.abs(v).max(0), 1e-12),
                         alim / np.maximum(np.abs(acc).max(0), 1e-12)]), axis=0) * (1 - 1e-3)
    return FourierTrajectory(center.copy(), traj.a * s[:, None], traj.b * s[:, None],
                             traj.period, traj.joint_names)


def design_excitation(robot: Robot, *, period: float = 10.0, harmonics: int = 5,
                      samples: int = 100, margin: float = 0.9, a_max: float | np.ndarray = 8.0,
                      offset: bool = True, maxiter: int = 30, seed: int = 0) -> Excitation:
    """Optimise a Fourier excitation trajectory for friction and base-parameter identification.

    Args:
        robot: The robot (limits from its URDF).
        period: Period in s.
        harmonics: Number of harmonics per joint.
        samples: Time samples per period in the condition number.
        margin: Fraction of the position half range and velocity limits to use.
        a_max: Acceleration limit in rad/s^2 (scalar or per joint).
        offset: Include the constant-offset friction columns.
        maxiter: L-BFGS-B iterations (0 keeps the seeded random start).
        seed: Seed of the random start.
    """
    if not (np.isfinite(period) and period > 0):
        raise InvalidParameter("period", period, "must be a positive duration in s")
    if harmonics < 1:
        raise InvalidParameter("harmonics", harmonics, "must be >= 1")
    if not 0 < margin <= 1:
        raise InvalidParameter("margin", margin, "must be in (0, 1]")
    if samples < 10:
        raise InvalidParameter("samples", samples, "use at least 10 samples per period")
    nv = robot.nv
    if robot.nq != robot.nv:
        raise InvalidParameter("robot", robot.name, "excitation needs one coordinate per DoF")
    center, half, vlim, alim = _limits(robot, margin, a_max)
    base = structural_base_columns(robot)
    t = np.arange(samples) * period / samples
    # dense enough that the peaks between check points exceed the limits by < 1e-3 (relative)
    t_check = np.linspace(0, period, max(8 * samples, 256 * harmonics), endpoint=False)
    rng = np.random.default_rng(seed)
    names = robot.dof_names

    def make(x: np.ndarray) -> FourierTrajectory:
        a, b = x.reshape(2, nv, harmonics)
        return _scaled(FourierTrajectory(center, a, b, period, names), center, half, vlim, alim,
                       t_check)

    def cost(x: np.ndarray) -> float:
        traj = make(x)
        q, v, acc = traj.sample(t)
        Y = regressor_batch(robot, q, v, acc)[:, :, base.index]
        F = np.zeros((samples, nv, nv * (3 if offset else 2)))
        for j in range(nv):
            cols = [np.sign(v[:, j]), v[:, j]] + ([np.ones(samples)] if offset else [])
            F[:, j, j * len(cols):(j + 1) * len(cols)] = np.column_stack(cols)
        A = np.concatenate([Y, F], axis=2).reshape(samples * nv, -1)
        c = condition_number(A)
        return float(np.log(c)) if np.isfinite(c) else 50.0

    x0 = (rng.normal(size=(2, nv, harmonics)) / np.arange(1, harmonics + 1)).ravel()
    c0 = cost(x0)
    it = 0
    x = x0
    if maxiter > 0:
        res = minimize(cost, x0, method="L-BFGS-B",
                       options={"maxiter": maxiter, "eps": 1e-4})
        if res.fun < c0:
            x = res.x
        it = int(res.nit)
    return Excitation(make(x), float(np.exp(cost(x))), float(np.exp(c0)), base.rank, it)


def excitation_log(robot: Robot, traj: FourierTrajectory, duration: float, dt: float,
                   friction: Any = None) -> JointLog:
    """The reference as a :class:`~forceobs.JointLog` (``tau`` = rigid-body + friction feedforward).

    ``friction`` is ``None`` (no friction feedforward), ``"robot"`` (the robot's default), a
    preset name, a JSON path or a model.

    The log's ``settings["trajectory"]`` holds the Fourier coefficients so that the simulator can
    regenerate ``q_ref, v_ref, a_ref`` exactly.
    """
    from ..friction import load_friction
    from ..log import JointLog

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
