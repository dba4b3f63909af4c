"""Computed-torque control with joint PD feedback (thesis 001, eq. 2.4): ``tau = M (a_ref + Kp e +
Kd de) + C v + g + tau_f - tau_ext`` in N m, held over each control interval, ``Kp = w^2``,
``Kd = 2 zeta w``. Friction on the measured velocity by default (``"reference"``: on ``v_ref``;
``"hybrid"``: ``sign(v_ref)`` for a joint at rest). docs/simulator.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from forceobs.errors import InvalidParameter
from forceobs.friction.law import FrictionModel


@dataclass
class ComputedTorque:
    """Computed torque + PD on a Pinocchio model.

    Attributes:
        model: Pinocchio model used for ``M``, ``C v`` and ``g`` (the true one in the thesis).
        friction: Friction model fed forward, or ``None``.
        bandwidth: PD natural frequency ``w`` in rad/s.
        damping_ratio: PD damping ratio ``zeta``.
        contact_feedforward: Subtract the measured ``tau_ext`` (eq. 2.4).
        friction_feedforward: ``"measured"``, ``"reference"`` or ``"hybrid"`` (see above).
    """

    model: pin.Model
    friction: FrictionModel | None = None
    bandwidth: float = 50.0
    damping_ratio: float = 1.0
    contact_feedforward: bool = True
    friction_feedforward: str = "measured"

    def __post_init__(self) -> None:
        if not self.bandwidth > 0 or not self.damping_ratio > 0:
            raise InvalidParameter("bandwidth", (self.bandwidth, self.damping_ratio),
                                   "PD bandwidth (rad/s) and damping ratio must be > 0")
        self.data = self.model.createData()
        self.kp = self.bandwidth ** 2
        self.kd = 2.0 * self.damping_ratio * self.bandwidth
        if self.friction_feedforward not in ("measured", "reference", "hybrid"):
            raise InvalidParameter("friction_feedforward", self.friction_feedforward,
                                   "use measured, reference or hybrid")
        self._same_space = self.model.nq == self.model.nv

    def torque(self, q: np.ndarray, v: np.ndarray, q_ref: np.ndarray, v_ref: np.ndarray,
               a_ref: np.ndarray, tau_ext: np.ndarray | None = None) -> np.ndarray:
        """Joint torque in N m to hold over the next control interval, shape (nv,)."""
        if self._same_space:
            e = q_ref - q
        else:
            e = pin.difference(self.model, q, q_ref)
        a_cmd = a_ref + self.kp * e + self.kd * (v_ref - v)
        tau = pin.rnea(self.model, self.data, q, v, a_cmd).copy()   # M a + C v + g
        if self.friction is not None:
            mode = self.friction_feedforward
            if mode == "measured":
                tau += self.friction.torque(v)
            elif mode == "reference":
                tau += self.friction.torque(v_ref)
            else:  # hybrid: measured, but a joint at rest is pushed the way the reference goes
                vv = np.where(v == 0.0, np.sign(v_ref) * 1e-9, v)
                tau += self.friction.torque(vv)
        if self.contact_feedforward and tau_ext is not None:
            tau -= tau_ext
        return tau
