"""Inertia parts and the observer's response to each (docs/detection.md, docs/sweep.md).

A part is a spatial inertia on one joint's body; ``dr_k`` is the residual of the observer on a
model holding part ``k`` alone (no torque, friction or rotor inertia), so a model error
``sum_k c_k part_k`` moves the residual by ``sum_k c_k dr_k``. :class:`PartTerms`,
:func:`part_responses` (a log), :class:`PartResponses` (a sample at a time).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from forceobs.errors import InvalidParameter
from forceobs.observers.momentum import (
    FilterStep,
    MomentumTerms,
    filter_residual,
    momentum_increments,
)

if TYPE_CHECKING:
    from forceobs.io.log import JointLog
    from forceobs.model.robot import Robot


def dynamic_parameters(inertia: pin.Inertia) -> np.ndarray:
    """The 10 dynamic parameters ``[m, m c, I]`` of a spatial inertia (Pinocchio's order)."""
    return np.asarray(inertia.toDynamicParameters(), float)


@dataclass
class InertialPart:
    """A spatial inertia attached to a joint's body, in that joint's frame.

    Attributes:
        name: Link or payload name.
        joint: Pinocchio joint index (1..njoints-1) carrying it.
        params: Dynamic parameters (10,) ``[m, m c, I]`` (Pinocchio's order, kg, kg m, kg m^2
            about the joint frame's origin), linear in the inertia.
    """

    name: str
    joint: int
    params: np.ndarray

    @property
    def mass(self) -> float:
        """Mass in kg."""
        return float(self.params[0])


def _payload_frame(robot: Robot) -> pin.Frame | None:
    for f in robot.model.frames:
        if f.name.lower().startswith("payload") and f.inertia.mass > 0:
            return f
    return None


def payload_part(robot: Robot, payload_mass: float = 1.0) -> InertialPart:
    """The payload: a ``payload*`` frame's inertia, else ``payload_mass`` kg at the tool frame."""
    f = _payload_frame(robot)
    if f is not None:
        return InertialPart(f.name, int(f.parentJoint),
                            dynamic_parameters(f.placement.act(f.inertia)))
    if not (np.isfinite(payload_mass) and payload_mass > 0):
        raise InvalidParameter("payload_mass", payload_mass, "must be > 0 kg")
    f = robot.model.frames[robot.frame_id()]
    point = pin.Inertia(float(payload_mass), np.zeros(3), np.zeros((3, 3)))
    return InertialPart("payload", int(f.parentJoint), dynamic_parameters(f.placement.act(point)))


def link_parts(robot: Robot, payload_mass: float = 1.0) -> list[InertialPart]:
    """Each joint's body inertia without the payload, one part per joint (named as the joint)."""
    model = robot.model
    pay = payload_part(robot, payload_mass)
    has_frame = _payload_frame(robot) is not None
    parts = []
    for jid in range(1, model.njoints):
        pi = dynamic_parameters(model.inertias[jid])
        if has_frame and jid == pay.joint:
            pi = pi - pay.params
        parts.append(InertialPart(str(model.names[jid]), jid, pi))
    return parts


#: Samples per block of :meth:`PartTerms.series` (memory O(block x joints x 36) beyond the log).
BLOCK = 4096


class PartTerms:
    """The observer's terms ``p`` and ``w = C^T v - g`` of each inertia part alone.

    For a spatial inertia ``I`` on the body of joint ``j`` both are linear in ``I`` and read from
    the joint Jacobians: with ``h = I V_j`` the body's spatial momentum (world axes) and
    ``f = I a_g`` its weight, ``p = J_j^T h`` and ``w = dJ_j^T h + J_j^T f`` (``C^T v = dT/dq``,
    and the time derivative of a world Jacobian column is ``V_i x S_i``), ``J_j`` the columns of
    the joints that support ``j``. One ``computeJointJacobiansTimeVariation`` a sample gives
    ``J``, ``dJ``, the placements and the body velocities, for all parts at once.

    Args:
        robot: The observer's model (its kinematics; the inertias come from ``parts``).
        parts: The inertia parts.
    """

    def __init__(self, robot: Robot, parts: Sequence[InertialPart]) -> None:
        model = robot.model
        self.model, self.data = model, model.createData()
        self.nv = model.nv
        self._joints = sorted({int(p.joint) for p in parts})
        slot = {j: i for i, j in enumerate(self._joints)}
        self._slot = np.array([slot[int(p.joint)] for p in parts], dtype=int)
        self._inertia = np.array([pin.Inertia.FromDynamicParameters(
            np.asarray(p.params, float)).matrix() for p in parts]).reshape(len(parts), 6, 6)
        self._support = np.zeros((len(parts), model.nv))
        for k, p in enumerate(parts):
            for i in model.supports[int(p.joint)]:
                jm = model.joints[i]
                self._support[k, jm.idx_v:jm.idx_v + jm.nv] = 1.0
        # per joint carrying a part: the columns of its supporting joints (its world velocity
        # is J (support * v)), and the gravity as a spatial acceleration (world)
        first = [list(self._slot).index(i) for i in range(len(self._joints))]
        self._jsupport = self._support[first]
        self._gravity = np.asarray(model.gravity.linear, float)
        self._xd1 = np.empty((1, len(self._joints), 6, 6))      # one sample's placements

    def __len__(self) -> int:
        return len(self._slot)

    def _kinematics(self, q: np.ndarray, v: np.ndarray, xd: np.ndarray) -> None:
        """One Pinocchio pass at ``(q, v)``: ``J``, ``dJ`` in ``self.data``, and the force
        action ``X*`` of each carrying joint's placement in ``xd (nj, 6, 6)`` (its transpose
        is the inverse motion action)."""
        data = self.data
        pin.computeJointJacobiansTimeVariation(self.model, data, q, v)
        oMi = data.oMi
        for i, j in enumerate(self._joints):
            xd[i] = oMi[j].toDualActionMatrix()

    def _terms(self, V: np.ndarray, J: np.ndarray, dJ: np.ndarray, xd: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
        """``p, w`` (S, P, nv) from the kinematics of S samples: J, dJ (S, 6, nv), xd (S, nj,
        6, 6), V (S, nv)."""
        S, nj = len(V), len(self._joints)
        vg = np.zeros((S, nj, 6, 2))
        # body velocities (world): J (support * v); the gravity as a spatial acceleration
        vg[:, :, :, 0] = (self._jsupport * V[:, None]) @ J.transpose(0, 2, 1)
        vg[:, :, :3, 1] = self._gravity
        local = xd.transpose(0, 1, 3, 2) @ vg                       # in the joint frames
        hf = xd[:, self._slot] @ (self._inertia @ local[:, self._slot])   # (S, P, 6, 2), world
        h, f = hf[..., 0], hf[..., 1]
        p = h @ J
        p *= self._support
        w = h @ dJ
        w += f @ J
        w *= self._support
        return p, w

    def at(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``p`` in kg m^2/s and ``w`` in N m of every part at one sample, (len(parts), nv)."""
        self._kinematics(q, v, self._xd1[0])
        p, w = self._terms(np.asarray(v, float)[None], self.data.J[None], self.data.dJ[None],
                           self._xd1)
        return p[0], w[0]

    def series(self, Q: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``p`` and ``w`` of every part over a series, (len(parts), N, nv) each."""
        Q, V = np.asarray(Q, float), np.asarray(V, float)
        N, nv, nj = len(Q), self.nv, len(self._joints)
        p, w = np.empty((len(self), N, nv)), np.empty((len(self), N, nv))
        for start in range(0, N, BLOCK):
            stop = min(N, start + BLOCK)
            S = stop - start
            J, dJ, xd = np.empty((S, 6, nv)), np.empty((S, 6, nv)), np.empty((S, nj, 6, 6))
            for s in range(S):
                self._kinematics(Q[start + s], V[start + s], xd[s])
                J[s], dJ[s] = self.data.J, self.data.dJ
            pb, wb = self._terms(V[start:stop], J, dJ, xd)
            p[:, start:stop], w[:, start:stop] = pb.transpose(1, 0, 2), wb.transpose(1, 0, 2)
        return p, w


def part_responses(robot: Robot, log: JointLog, parts: Sequence[InertialPart],
                   gain: np.ndarray, method: str = "exact", torque_hold: str = "zoh"
                   ) -> np.ndarray:
    """Residual responses ``(len(parts), N, nv)`` in N m to a +100 % change of each part.

    Each is the observer over ``log`` (``t, q, v``) on a model holding only that part (no torque,
    friction or rotor inertia). ``gain`` K in 1/s (nv,).
    """
    P, N, nv = len(parts), len(log), robot.nv
    if P == 0:
        return np.zeros((0, N, nv))
    p, w = PartTerms(robot, parts).series(log.q, log.v)
    # all parts as one (N, P nv) series
    flat = lambda x: x.transpose(1, 0, 2).reshape(N, P * nv)  # noqa: E731
    terms = MomentumTerms(flat(p), flat(w))
    zero = np.zeros((N, P * nv))
    dy = momentum_increments(terms, log.t, zero, zero, None, torque_hold)
    r = filter_residual(dy, np.diff(log.t), np.tile(np.asarray(gain, float), P), method)
    return r.reshape(N, P, nv).transpose(1, 0, 2).copy()


class PartResponses:
    """:func:`part_responses` one sample at a time: ``update(t, q, v)`` gives every part's
    response (len(parts), nv) in N m, the observer's filter step (:class:`~forceobs.observers.
    momentum.FilterStep`) on all parts as one array.

    Args:
        robot: The observer's model (its kinematics; the inertias come from ``parts``).
        parts: The inertia parts.
        gain: K in 1/s (nv,).
        method: ``exact`` or ``euler`` (as the observer).
    """

    def __init__(self, robot: Robot, parts: Sequence[InertialPart], gain: np.ndarray,
                 method: str = "exact") -> None:
        self.terms = PartTerms(robot, parts)
        self._K = np.asarray(gain, float)
        self.method = method
        self.reset()

    def __len__(self) -> int:
        return len(self.terms)

    def reset(self) -> None:
        """Forget all samples (the next update seeds the responses at zero)."""
        n = (len(self.terms), self.terms.nv)
        self._filter = FilterStep(self._K, self.method)
        self.residual = np.zeros(n)
        self._t: float | None = None
        self._p, self._half = np.zeros(n), np.zeros(n)

    def update(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Feed one sample (``t`` increasing, checked by the caller); the responses
        (len(parts), nv) in N m, the array is kept (copy it to store it)."""
        p, w = self.terms.at(q, v)
        half = w
        half *= 0.5
        if self._t is None:
            r = np.zeros_like(p)
        else:
            # y = (p+ - p) / h - (w + w+) / 2: the observer's with no torque, no friction
            flt = self._filter
            flt.interval(t - self._t)
            y = p - self._p
            y *= flt.inv_h
            y -= self._half
            y -= half
            r = flt.step(self.residual, y)
        self.residual = r
        self._t, self._p, self._half = t, p, half
        return r
