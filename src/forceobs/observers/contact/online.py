"""Streaming detection and isolation: ``ContactDetector.update(t, q, v, tau)`` like the observer.

The bounds equal the batch :func:`~.detect.thresholds` to rounding (docs/detection.md). An alarm
comes at the ``min_samples``-th sample outside them (the batch also flags the run back to its
start and merges close events); isolation as ``isolate(hold=True)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from forceobs.checks import per_joint
from forceobs.errors import InvalidParameter
from forceobs.friction import load_friction
from forceobs.io.log import JointLog
from forceobs.observers.contact.detect import FrictionBands, Uncertainty, noise_sigma
from forceobs.observers.contact.isolate import SampleIsolation, link_names
from forceobs.observers.momentum import (
    METHODS,
    FilterStep,
    FrictionSpec,
    MomentumObserver,
    estimate_residual,
    gains_vector,
)
from forceobs.observers.parts import PartResponses, link_parts, payload_part

if TYPE_CHECKING:
    from forceobs.model.robot import Robot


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
            sigma = per_joint("noise", noise, nv, bound=">= 0", unit="N m")
        self.sigma = sigma
        self.margin = n_sigma * sigma
        links = link_parts(robot, payload_mass)
        c_mass = per_joint("mass", self.unc.mass, len(links), bound=">= 0", unit="fraction")
        chosen = [(c, p) for c, p in zip(c_mass, links, strict=True) if c > 0]
        if self.unc.payload > 0:
            chosen.append((self.unc.payload, payload_part(robot, payload_mass)))
        self._weights = np.array([float(c) for c, _ in chosen])
        self._parts = PartResponses(robot, [p for _, p in chosen], self._K, method) \
            if chosen else None
        self._c_arm = per_joint("armature", self.unc.armature, nv, bound=">= 0",
                                unit="fraction") * np.asarray(robot.model.armature, float)
        self._bands = FrictionBands.resolve(self._friction, nv, self.unc)
        self.reset()

    def reset(self) -> None:
        """Forget all samples (the next update seeds every observer)."""
        self.observer.reset()
        if self._parts is not None:
            self._parts.reset()
        nv = self.robot.nv
        self._t: float | None = None
        self._filter = FilterStep(self._K, self.method)
        self._filt = np.zeros((3, nv))      # sliding friction, stuck friction, rotor inertia
        self._prev = np.zeros((3, nv))      # read only once _t is set
        self._count = 0
        self._m: np.ndarray | None = None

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
            # the friction bands' bound (input +-b, trapezoid) and the rotor inertia's response
            # (p = c_arm v, no w), through the observer's filter step
            flt = self._filter
            flt.interval(t - self._t)
            f = self._filt
            f[:2] = flt.bound_step(f[:2], 0.5 * (self._prev[:2] + cur[:2]))
            f[2] = flt.step(f[2], (cur[2] - self._prev[2]) * flt.inv_h)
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
