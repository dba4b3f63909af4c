"""The observer evaluated by superposition in its model parameters, and the brute-force re-run.

The residual is linear in ``dy`` (:func:`~forceobs.observers.momentum.filter_residual`), ``dy``
affine in the friction (eq. 3.4) and inertial parameters (eq. 2.5-2.11), and for a fixed
Jacobian the force (eq. 2.13) linear in ``r``: ``r(c) = r_0 + sum_k c_k dr_k``, ``F(c) = F_0 +
sum_k c_k dF_k`` for fractions ``c_k`` of the nominal values, one observer run per basis
(Coulomb or viscous per joint; inertia parts, :func:`forceobs.observers.parts.part_responses`).
:func:`rerun` is the brute force. docs/sweep.md.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from forceobs.friction import load_friction
from forceobs.observers.momentum import (
    FrictionSpec,
    MomentumTerms,
    estimate_residual,
    filter_residual,
    gains_vector,
    momentum_increments,
)
from forceobs.observers.parts import part_responses
from forceobs.observers.residual import trapezoid
from forceobs.observers.wrench import WrenchEstimator
from forceobs.sensitivity import perturb

if TYPE_CHECKING:
    from forceobs.io.log import JointLog
    from forceobs.model.robot import Robot


class Superposition:
    """Nominal observer run over one log, and its responses to unit parameter changes.

    Args:
        robot: The observer's nominal model (the simulated robot).
        log: Joint log with ground truth.
        gain, friction, method, torque_hold: As :func:`estimate_residual` (K in 1/s).
        frame: Contact frame (default: the log's frame, else the tool frame).
        payload_mass: Point payload in kg for robots without a ``payload`` frame.

    Attributes:
        r0: Nominal residual (N, nv) in N m.
        f0: Nominal force estimate (N, 3) in N, world axes at the frame origin.
        J: Linear rows of the frame Jacobian (N, 3, nv), world axes.
    """

    def __init__(self, robot: Robot, log: JointLog, *, gain: float | np.ndarray = 1000.0,
                 friction: FrictionSpec = "robot", method: str = "exact",
                 torque_hold: str = "zoh", frame: str | None = None,
                 payload_mass: float = 1.0) -> None:
        log.validate(robot)
        self.robot, self.log = robot, log
        self.K = gains_vector(gain, robot.nv)
        self.method, self.torque_hold = method, torque_hold
        self.friction = load_friction(friction, robot)
        self.payload_mass = payload_mass
        self.frame = frame or log.frame or robot.tool_frame
        self.h = np.diff(log.t)
        self.terms = MomentumTerms.compute(robot, log.q, log.v)
        dy0 = momentum_increments(self.terms, log.t, log.v, log.tau, self.friction, torque_hold)
        self.r0 = filter_residual(dy0, self.h, self.K, method)
        self.estimator = WrenchEstimator(robot, self.frame, components="force")
        self.frame = self.estimator.frame
        self.J = self.estimator.jacobians(log.q)
        self.f0, self.condition = self.estimator.solve(self.J, self.r0)
        self._bases: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    def units(self, parameter: str) -> list[str]:
        """Names of the basis units of a linear parameter (joints, links or the payload)."""
        return perturb.targets(self.robot, parameter)

    def basis(self, parameter: str) -> tuple[np.ndarray, np.ndarray]:
        """Responses to a +100 % change of each unit: ``dr (U, N, nv)`` N m, ``dF (U, N, 3)`` N."""
        perturb.check_parameter(parameter)
        if parameter not in perturb.LINEAR:
            raise ValueError(f"{parameter} is not linear; use rerun()")
        if parameter in self._bases:
            return self._bases[parameter]
        log, N, nv = self.log, len(self.log), self.robot.nv
        if parameter in ("coulomb", "viscous"):
            fr = perturb.coulomb_viscous(self.friction, parameter)
            s, v = fr.regressor(log.v)
            col = fr.Fc * s if parameter == "coulomb" else fr.Fv * v        # (N, nv)
            dy = trapezoid(col, self.h)                                     # eq. 3.4 terms
            dr_all = filter_residual(dy, self.h, self.K, self.method)      # per column
            dr = np.zeros((nv, N, nv))
            for j in range(nv):
                dr[j, :, j] = dr_all[:, j]
        else:
            parts = (perturb.link_parts(self.robot, self.payload_mass) if parameter == "mass"
                     else [perturb.payload_part(self.robot, self.payload_mass)])
            dr = part_responses(self.robot, log, parts, self.K, self.method, self.torque_hold)
        dF = np.stack([self.estimator.solve(self.J, d)[0] for d in dr])
        self._bases[parameter] = (dr, dF)
        return dr, dF

    def evaluate(self, parameter: str, coeffs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residuals (L, N, nv) and forces (L, N, 3) for coefficient rows ``coeffs (L, U)``.

        ``coeffs[l, k]`` is the relative change (fraction, 0.1 = +10 %) of unit ``k`` at level l.
        """
        dr, dF = self.basis(parameter)
        c = np.atleast_2d(np.asarray(coeffs, float))
        r = self.r0 + np.einsum("lk,kni->lni", c, dr)
        f = self.f0 + np.einsum("lk,kni->lni", c, dF)
        return r, f

    def one_at_a_time(self, parameter: str, levels_pct: np.ndarray, unit: int | None
                      ) -> tuple[np.ndarray, np.ndarray]:
        """Residuals and forces at each level (in %) for one unit, or all units (``None``)."""
        U = len(self.units(parameter))
        c = np.zeros((len(levels_pct), U))
        if unit is None:
            c[:] = np.asarray(levels_pct, float)[:, None] / 100.0
        else:
            c[:, unit] = np.asarray(levels_pct, float) / 100.0
        return self.evaluate(parameter, c)


def rerun(robot: Robot, log: JointLog, parameter: str, target: str, level: float, *,
          gain: float | np.ndarray = 1000.0, friction: FrictionSpec = "robot",
          method: str = "exact", torque_hold: str = "zoh", frame: str | None = None,
          payload_mass: float = 1.0, terms: MomentumTerms | None = None
          ) -> tuple[np.ndarray, np.ndarray]:
    """Brute force: the full observer with the perturbed model. Returns ``(r (N, nv), F (N, 3))``.

    Args:
        terms: Nominal :class:`MomentumTerms`, reused when the perturbation leaves them unchanged
            (friction and frame offsets).
    """
    nominal = load_friction(friction, robot)
    frame = frame or log.frame or robot.tool_frame
    model, fr, fname = perturb.perturbed_observer(robot, nominal, parameter, target, level,
                                                  frame=frame, payload_mass=payload_mass)
    reuse = terms if model is robot or parameter == "offset" else None
    r = estimate_residual(model, log, gain=gain, friction=fr, method=method,
                          torque_hold=torque_hold, terms=reuse)
    est = WrenchEstimator(model, fname, components="force")
    f, _ = est.solve(est.jacobians(log.q), r)
    return r, f
