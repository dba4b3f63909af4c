"""Streaming detection and isolation: ``ContactDetector.update(t, q, v, tau)`` like the observer.

Every part of the bound is causal (docs/detection.md), so it runs sample by sample: the residual
from a :class:`~forceobs.observers.momentum.MomentumObserver`, the inertia parts all together
from one kinematics pass (:class:`PartObservers`: the observer of the model holding each
uncertain part alone, no torque, no friction), the rotor inertias and the friction bands through
the observer's recursion. The bounds equal the batch
:func:`~forceobs.observers.contact.detect.thresholds` to rounding. An alarm is raised at
the ``min_samples``-th consecutive sample outside the bounds (the batch flags the whole run back
to its first sample, and merges close events, which a causal detector cannot); the link is
isolated as the batch ``isolate(hold=True)`` does, accumulating from the run's first sample.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from forceobs.errors import InvalidParameter
from forceobs.friction import load_friction
from forceobs.io.log import JointLog
from forceobs.observers.contact.detect import FrictionBands, Uncertainty, band_values, noise_sigma
from forceobs.observers.contact.isolate import SampleIsolation, link_names
from forceobs.observers.momentum import (
    METHODS,
    FrictionSpec,
    MomentumObserver,
    gains_vector,
    interval_factor,
)

if TYPE_CHECKING:
    from forceobs.model.robot import Robot
    from forceobs.sensitivity.perturb import InertialPart


class PartObservers:
    """The observer's response to each inertia part alone, all parts in one kinematics pass.

    For a spatial inertia ``I`` on the body of joint ``j`` the momentum and the state term of the
    observer are linear in ``I`` and read from the joint Jacobians: with ``h = I V_j`` the body's
    spatial momentum (world axes) and ``f = I a_g`` its weight, ``p = J_j^T h`` and
    ``w = C^T v - g = dJ_j^T h + J_j^T f`` (``C^T v = dT/dq``, and the time derivative of a
    world Jacobian column is ``V_i x S_i``), where ``J_j`` keeps the columns of the joints that
    support ``j``. One ``computeJointJacobiansTimeVariation`` gives ``J``, ``dJ``, the placements
    and the body velocities; every part is then two small products, and the observer recursion
    (no torque, no friction) runs on all parts as one array. Equal, to rounding, to a
    :class:`~forceobs.observers.momentum.MomentumObserver` on the model holding that part alone
    (``perturb.only_part``): the per-part observers cost one Pinocchio pass each.

    Args:
        robot: The observer's model (its kinematics; the inertias come from ``parts``).
        parts: The inertia parts (:class:`~forceobs.sensitivity.perturb.InertialPart`).
        gain: K in 1/s (nv,).
        method: ``exact`` or ``euler`` (as the observer).
    """

    def __init__(self, robot: Robot, parts: Sequence[InertialPart], gain: np.ndarray,
                 method: str) -> None:
        model = robot.model
        self.model, self.data = model, model.createData()
        self._K = np.asarray(gain, float)
        self.method = method
        self._joints = sorted({int(p.joint) for p in parts})
        slot = {j: i for i, j in enumerate(self._joints)}
        self._slot = np.array([slot[int(p.joint)] for p in parts], dtype=int)
        self._inertia = np.array([pin.Inertia.FromDynamicParameters(
            np.asarray(p.params, float)).matrix() for p in parts]).reshape(len(parts), 6, 6)
        self._support = np.zeros((len(parts), robot.nv))
        for k, p in enumerate(parts):
            for i in model.supports[int(p.joint)]:
                jm = model.joints[i]
                self._support[k, jm.idx_v:jm.idx_v + jm.nv] = 1.0
        # per joint carrying a part: the columns of its supporting joints (its world velocity
        # is J (support * v)), and the gravity as a spatial acceleration (world)
        self._jsupport = self._support[[list(self._slot).index(i) for i in
                                        range(len(self._joints))]]
        self._vg = np.zeros((len(self._joints), 6, 2))
        self._vg[:, :3, 1] = np.asarray(model.gravity.linear, float)
        self.reset()

    def __len__(self) -> int:
        return len(self._slot)

    def reset(self) -> None:
        """Forget all samples (the next update seeds the responses at zero)."""
        n = (len(self._slot), self.model.nv)
        self.residual = np.zeros(n)
        self._t: float | None = None
        self._h = -1.0
        self._inv_h = 0.0
        self._em1 = np.zeros(self.model.nv)
        self._p, self._half = np.zeros(n), np.zeros(n)

    def terms(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``p`` and ``w = C^T v - g`` of every part (len(parts), nv) at one sample."""
        model, data = self.model, self.data
        pin.computeJointJacobiansTimeVariation(model, data, q, v)
        J = data.J
        oMi = data.oMi
        # force action X* of each joint's placement; its transpose is the inverse motion action
        xd = np.array([oMi[j].toDualActionMatrix() for j in self._joints])
        vg = self._vg
        vg[:, :, 0] = (self._jsupport * v) @ J.T                 # body velocities, world
        local = xd.transpose(0, 2, 1) @ vg                       # in the joint frames
        hf = xd[self._slot] @ (self._inertia @ local[self._slot])   # (P, 6, 2), world
        h, f = hf[:, :, 0], hf[:, :, 1]
        p = h @ J
        p *= self._support
        w = h @ data.dJ
        w += f @ J
        w *= self._support
        return p, w

    def update(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Feed one sample (``t`` increasing, checked by the caller); the responses
        (len(parts), nv) in N m, the array is kept (copy it to store it)."""
        p, w = self.terms(q, v)
        half = w
        half *= 0.5
        if self._t is None:
            r = np.zeros_like(p)
        else:
            # the observer's filter (MomentumObserver.update) with no torque, on all parts
            h = t - self._t
            if abs(h - self._h) > 1e-12 * h:           # as MomentumObserver: clock rounding
                self._h, self._inv_h = h, 1.0 / h
                self._em1 = interval_factor(self._K, h, self.method)
            y = p - self._p
            y *= self._inv_h
            y -= self._half
            y -= half
            y -= self.residual
            y *= self._em1
            r = self.residual - y
        self.residual = r
        self._t, self._p, self._half = t, p, half
        return r


@dataclass
class ContactStatus:
    """One update of :class:`ContactDetector`.

    Attributes:
        residual: Residual (nv,) in N m.
        bound: Its bound (nv,) in N m.
        outside: Any joint outside its bound at this sample.
        detected: Alarm (``min_samples`` consecutive samples outside).
        onset: This sample starts an alarm.
        link: Joint index of the touched body, -1 without an alarm.
        confidence: In [0, 1], 0 without an alarm.
    """

    residual: np.ndarray
    bound: np.ndarray
    outside: bool
    detected: bool
    onset: bool
    link: int
    confidence: float


class ContactDetector:
    """Residual, bounds, alarm and touched link, one sample at a time.

    Args:
        robot: The observer's model.
        noise: The residual's noise level: a contact-free :class:`JointLog` to measure it on
            (:func:`~.detect.noise_sigma`), or standard deviations (nv,) in N m.
        uncertainty: Parameter bands (default :class:`Uncertainty`()).
        gain, friction, method, torque_hold: As :class:`MomentumObserver`.
        n_sigma: Noise margin in standard deviations.
        min_samples: Consecutive samples outside the bounds before an alarm.
        payload_mass: Point payload in kg for robots without a payload frame.
        isolate: Also name the touched link (one Jacobian per link per alarm sample).
    """

    def __init__(self, robot: Robot, noise: JointLog | np.ndarray, *,
                 uncertainty: Uncertainty | None = None, gain: float | np.ndarray = 1000.0,
                 friction: FrictionSpec = "robot", method: str = "exact",
                 torque_hold: str = "zoh", n_sigma: float = 4.0, min_samples: int = 2,
                 payload_mass: float = 1.0, isolate: bool = True) -> None:
        from forceobs.observers.momentum import estimate_residual
        from forceobs.sensitivity import perturb

        if method not in METHODS:
            raise InvalidParameter("method", method, f"use one of {', '.join(METHODS)}")
        if int(min_samples) != min_samples or min_samples < 1:
            raise InvalidParameter("min_samples", min_samples, "must be an integer >= 1")
        if not (np.isfinite(n_sigma) and n_sigma >= 0):
            raise InvalidParameter("n_sigma", n_sigma, "must be a finite number >= 0")
        self.robot = robot
        self.unc = Uncertainty() if uncertainty is None else uncertainty
        nv = robot.nv
        self._K = gains_vector(gain, nv)
        self._friction = load_friction(friction, robot)
        self.method, self.torque_hold = method, torque_hold
        self.min_samples = int(min_samples)
        self.isolate = isolate
        self.names = link_names(robot)
        self._isolation = SampleIsolation(robot) if isolate else None
        self.observer = MomentumObserver(robot, self._K, self._friction, method, torque_hold)
        if isinstance(noise, JointLog):
            free = estimate_residual(robot, noise, gain=self._K, friction=self._friction,
                                     method=method, torque_hold=torque_hold)
            sigma = noise_sigma(free, noise.t, self._K, method)
        else:
            sigma = band_values("noise", noise, nv, "N m")
        self.sigma = sigma
        self.margin = n_sigma * sigma
        links = perturb.link_parts(robot, payload_mass)
        c_mass = band_values("mass", self.unc.mass, len(links), "fraction")
        chosen = [(c, p) for c, p in zip(c_mass, links, strict=True) if c > 0]
        if self.unc.payload > 0:
            chosen.append((self.unc.payload, perturb.payload_part(robot, payload_mass)))
        self._weights = np.array([float(c) for c, _ in chosen])
        self._parts = PartObservers(robot, [p for _, p in chosen], self._K, method) \
            if chosen else None
        self._c_arm = band_values("armature", self.unc.armature, nv, "fraction") * \
            np.asarray(robot.model.armature, float)
        self._bands = FrictionBands.resolve(self._friction, nv, self.unc)
        self.reset()

    def reset(self) -> None:
        """Forget all samples (the next update seeds every observer)."""
        self.observer.reset()
        if self._parts is not None:
            self._parts.reset()
        nv = self.robot.nv
        self._t: float | None = None
        self._h = -1.0
        self._filt = np.zeros((3, nv))      # sliding friction, stuck friction, rotor inertia
        self._prev = np.zeros((3, nv))      # read only once _t is set
        self._count = 0
        self._m: np.ndarray | None = None

    def _coeffs(self, h: float) -> None:
        """``r+ = a r + c dy`` for a step ``h``: ``a`` of the rotor-inertia response, ``|a|``
        for the bound of a band (see the batch), and ``c``, ``c h / 2``."""
        K = self._K
        self._h = h
        if self.method == "euler":
            self._a = 1.0 - K * h
            self._c = K.copy()
        else:
            self._a = np.exp(-K * h)
            self._c = (1.0 - self._a) / h
        self._a_pos = np.abs(self._a)[None]
        self._ch2 = (self._c * 0.5 * h)[None]

    def update(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> ContactStatus:
        """Feed one sample; returns the residual, its bound, the alarm and the link."""
        r = self.observer.update(t, q, v, tau)      # checks t, the shapes and finiteness
        t = float(t)
        v = np.asarray(v, float)
        q = np.asarray(q, float)
        if self._parts is not None:
            bound = self._weights @ np.abs(self._parts.update(t, q, v))
        else:
            bound = np.zeros_like(v)
        cur = np.empty_like(self._prev)
        cur[0], cur[1] = self._bands.errors(v)
        np.multiply(self._c_arm, v, out=cur[2])
        if self._t is not None:
            h = t - self._t
            if abs(h - self._h) > 1e-12 * h:          # as the observer: clock rounding
                self._coeffs(h)
            f = self._filt
            f[:2] *= self._a_pos
            f[:2] += self._ch2 * (self._prev[:2] + cur[:2])
            f[2] *= self._a
            f[2] += self._c * (cur[2] - self._prev[2])
        self._t, self._prev = t, cur
        bound += self._filt[0]
        bound += self._filt[1]
        bound += np.abs(self._filt[2])
        bound += self.margin
        outside = bool((np.abs(r) > bound).any())
        self._count = self._count + 1 if outside else 0
        detected = self._count >= self.min_samples
        link, conf = -1, 0.0
        iso = self._isolation
        if iso is not None and outside:
            m = iso.misfits(q, r, bound)
            self._m = m if self._m is None or self._count == 1 else np.maximum(self._m, m)
        elif not outside:
            self._m = None
        if iso is not None and detected and self._m is not None:
            link, conf = iso.decide(self._m)
        return ContactStatus(r, bound, outside, detected,
                             detected and self._count == self.min_samples, link, conf)

    def run(self, log: JointLog) -> dict[str, Any]:
        """Feed a whole log; arrays ``residual, bound, detected, onset, link, confidence``."""
        log.validate(self.robot)
        self.reset()
        out = [self.update(log.t[k], log.q[k], log.v[k], log.tau[k]) for k in range(len(log))]
        return {"residual": np.array([s.residual for s in out]),
                "bound": np.array([s.bound for s in out]),
                "detected": np.array([s.detected for s in out]),
                "onset": np.array([s.onset for s in out]),
                "link": np.array([s.link for s in out]),
                "confidence": np.array([s.confidence for s in out])}
