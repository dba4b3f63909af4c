"""Online (adaptive) Coulomb friction from the momentum residual (thesis 001, sec. 5.2).

``d Fc_hat_j / dt = -gamma r_j sign(qd_j)``, ``Fc_hat_j >= 0``, held at low speed, near
reversals and in contact (docs/friction.md). The observer runs without friction; the changing
compensation is added by linearity, ``r = r_nofriction + z`` with
``z_k+1 = e^{-K h} z_k + (1 - e^{-K h}) (tau_f_hat,k + tau_f_hat,k+1) / 2``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from forceobs.checks import per_joint
from forceobs.errors import InvalidParameter
from forceobs.friction.law import CoulombViscous, FrictionModel
from forceobs.friction.presets import load_friction

if TYPE_CHECKING:
    from forceobs.io.log import JointLog
    from forceobs.model.robot import Robot
    from forceobs.observers.momentum import MomentumObserver


@dataclass
class OnlineCoulombResult:
    """Time history of the adaptive Coulomb estimate.

    Attributes:
        t: Time in s, (N,).
        Fc: Coulomb estimate in N m per sample, (N, nv).
        residual: The compensated residual in N m, (N, nv).
        held: Where adaptation was held, (N, nv).
        model: The friction model with the final ``Fc``.
    """

    t: np.ndarray
    Fc: np.ndarray
    residual: np.ndarray
    held: np.ndarray
    model: CoulombViscous


@dataclass
class AdaptiveCoulomb:
    """Streaming adaptive Coulomb estimator: ``update(t, q, v, tau)`` returns ``Fc_hat`` (nv,).

    Attributes:
        base: Friction to start from (``Fv``, ``F0``, initial ``Fc``): a model, a preset name, a
            JSON path, or ``"robot"``.
        gain: Observer gain K in 1/s (50 by default: the residual's noise grows with K).
        rate: Adaptation rate gamma in 1/s (``Fc`` error decays about as ``exp(-gamma t)``).
        v_min: Hold joints slower than this, rad/s.
        contact_threshold: Hold all joints while any ``|r_j|`` exceeds this (N m); ``None`` off.
        settle: Hold this long (s) after contact ends or a joint reverses (default ``5 / gain``).
        fc0: Initial Coulomb values (scalar or per joint) overriding ``base``'s.
    """

    robot: Robot
    base: FrictionModel | str | Path = "robot"
    gain: float = 50.0
    rate: float = 2.0
    v_min: float = 0.05
    contact_threshold: float | None = None
    settle: float | None = None
    fc0: float | np.ndarray | None = None
    _obs: MomentumObserver = field(init=False, repr=False)

    def __post_init__(self) -> None:
        from forceobs.observers.momentum import MomentumObserver

        for name in ("gain", "rate"):
            val = getattr(self, name)
            if not (np.isfinite(val) and val > 0):
                raise InvalidParameter(name, val, "must be a positive number (1/s)")
        if self.contact_threshold is not None and not self.contact_threshold > 0:
            raise InvalidParameter("contact_threshold", self.contact_threshold, "must be > 0 N m")
        base = self.robot.friction if self.base == "robot" else load_friction(self.base,
                                                                               self.robot)
        nv = self.robot.nv
        if base is None:
            base = CoulombViscous(self.robot.dof_names, np.zeros(nv), np.zeros(nv))
        if not isinstance(base, CoulombViscous):
            raise InvalidParameter("base", getattr(base, "kind", base),
                                   "the adaptive estimate needs a coulomb-viscous model")
        self.model = CoulombViscous(list(base.joint_names), base.Fc.copy(), base.Fv.copy(),
                                    base.F0.copy(), base.velocity_scale)
        if self.fc0 is not None:
            self.model.Fc = per_joint("fc0", self.fc0, nv, bound=">= 0", unit="N m")
        if self.settle is None:
            self.settle = 5.0 / self.gain
        self._settle = float(self.settle)
        self._obs = MomentumObserver(self.robot, gain=self.gain, friction=None, method="exact")
        self.reset()

    def reset(self) -> None:
        """Restart the observer (the Coulomb estimate is kept)."""
        self._obs.reset()
        self._z = np.zeros(self.robot.nv)
        self._prev: tuple[float, np.ndarray] | None = None
        self._hold_until = -np.inf
        self._sign = np.zeros(self.robot.nv)
        self._last_flip = np.full(self.robot.nv, -np.inf)
        self.residual = np.zeros(self.robot.nv)
        self.held = np.ones(self.robot.nv, bool)

    def update(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
               contact: bool = False) -> np.ndarray:
        """Feed one sample (``contact`` forces a hold); returns the current ``Fc_hat`` (nv,)."""
        r0 = self._obs.update(t, q, v, tau)
        v = np.asarray(v, float)
        tf = self.model.torque(v)
        if self._prev is not None:
            t_prev, tf_prev = self._prev
            h = float(t) - t_prev
            a = np.exp(-self.gain * h)
            self._z = a * self._z + (1.0 - a) * 0.5 * (tf_prev + tf)
        self.residual = r = r0 + self._z
        if contact or (self.contact_threshold is not None
                       and np.abs(r).max() > self.contact_threshold):
            self._hold_until = float(t) + self._settle
        sign = np.sign(v)
        self._last_flip = np.where(sign != self._sign, float(t), self._last_flip)
        self._sign = sign
        held = (np.abs(v) <= self.v_min) | (float(t) <= self._hold_until) | \
            (float(t) <= self._last_flip + self._settle)
        if self._prev is not None:
            h = float(t) - self._prev[0]
            step = -self.rate * h * r * np.sign(v)
            self.model.Fc = np.where(held, self.model.Fc, np.maximum(self.model.Fc + step, 0.0))
        self.held = held
        # the compensation over the next interval starts from the updated model at this sample
        self._prev = (float(t), self.model.torque(v))
        return self.model.Fc.copy()


def adapt_coulomb(robot: Robot, log: JointLog, *, base: FrictionModel | str | Path = "robot",
                  gain: float = 50.0, rate: float = 2.0, v_min: float = 0.05,
                  contact_threshold: float | None = None,
                  settle: float | None = None, fc0: float | np.ndarray | None = None,
                  use_log_contact: bool = False) -> OnlineCoulombResult:
    """Run :class:`AdaptiveCoulomb` over a log (the options as its attributes).

    ``use_log_contact``: also hold where ``log.contact`` is true (a simulated log's ground truth).
    """
    log.validate(robot)
    est = AdaptiveCoulomb(robot, base=base, gain=gain, rate=rate, v_min=v_min,
                          contact_threshold=contact_threshold, settle=settle, fc0=fc0)
    n = len(log.t)
    Fc = np.empty((n, robot.nv))
    res = np.empty((n, robot.nv))
    held = np.empty((n, robot.nv), bool)
    contact = log.contact if (use_log_contact and log.contact is not None) else np.zeros(n, bool)
    for k in range(n):
        Fc[k] = est.update(log.t[k], log.q[k], log.v[k], log.tau[k], bool(contact[k]))
        res[k] = est.residual
        held[k] = est.held
    return OnlineCoulombResult(log.t.copy(), Fc, res, held, est.model)
