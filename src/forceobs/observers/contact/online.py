"""Streaming detection and isolation: ``ContactDetector.update(t, q, v, tau)`` like the observer.

Every part of the bound is causal (docs/detection.md), so it runs sample by sample: the residual
from a :class:`~forceobs.observers.momentum.MomentumObserver`, the inertia parts from one
observer per uncertain part (the model holding that part alone, no torque, no friction), the
rotor inertias and the friction bands through the observer's recursion. The bounds equal the
batch :func:`~forceobs.observers.contact.detect.thresholds` to rounding. An alarm is raised at
the ``min_samples``-th consecutive sample outside the bounds (the batch flags the whole run back
to its first sample, and merges close events, which a causal detector cannot); the link is
isolated as the batch ``isolate(hold=True)`` does, accumulating from the run's first sample.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from forceobs.errors import InvalidParameter
from forceobs.friction import load_friction
from forceobs.io.log import JointLog
from forceobs.observers.contact.detect import FrictionBands, Uncertainty, band_values, noise_sigma
from forceobs.observers.contact.isolate import decide, link_misfits, link_names
from forceobs.observers.momentum import METHODS, FrictionSpec, MomentumObserver, gains_vector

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
        from forceobs.observers.momentum import momentum_residual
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
        self.observer = MomentumObserver(robot, self._K, self._friction, method, torque_hold)
        if isinstance(noise, JointLog):
            free = momentum_residual(robot, noise, gain=self._K, friction=self._friction,
                                     method=method, torque_hold=torque_hold)
            sigma = noise_sigma(free, noise.t, self._K)
        else:
            sigma = band_values("noise", noise, nv, "N m")
        self.sigma = sigma
        self.margin = n_sigma * sigma
        links = perturb.link_parts(robot, payload_mass)
        c_mass = band_values("mass", self.unc.mass, len(links), "fraction")
        chosen = [(c, p) for c, p in zip(c_mass, links, strict=True) if c > 0]
        if self.unc.payload > 0:
            chosen.append((self.unc.payload, perturb.payload_part(robot, payload_mass)))
        self._parts = [(float(c), MomentumObserver(perturb.only_part(robot, p), self._K, None,
                                                   method, torque_hold)) for c, p in chosen]
        self._c_arm = band_values("armature", self.unc.armature, nv, "fraction") * \
            np.asarray(robot.model.armature, float)
        self._bands = FrictionBands.resolve(self._friction, nv, self.unc)
        self.reset()

    def reset(self) -> None:
        """Forget all samples (the next update seeds every observer)."""
        self.observer.reset()
        for _, obs in self._parts:
            obs.reset()
        nv = self.robot.nv
        self._t: float | None = None
        self._filt = np.zeros((3, nv))      # sliding friction, stuck friction, rotor inertia
        self._prev: np.ndarray | None = None
        self._count = 0
        self._m: np.ndarray | None = None

    def _coeffs(self, h: float, positive: bool) -> tuple[np.ndarray, np.ndarray]:
        """``r+ = a r + c dy``; ``positive``: the bound of a band (``|a|``, see the batch)."""
        K = self._K
        if self.method == "euler":
            a = 1.0 - K * h
            return (np.abs(a) if positive else a), K.copy()
        a = np.exp(-K * h)
        return a, (1.0 - a) / h

    def update(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> ContactStatus:
        """Feed one sample; returns the residual, its bound, the alarm and the link."""
        r = self.observer.update(t, q, v, tau)
        v = np.asarray(v, float)
        zero = np.zeros_like(v)
        model_bound = np.zeros_like(v)
        for weight, obs in self._parts:
            model_bound += weight * np.abs(obs.update(t, q, v, zero))
        sliding, stuck = self._bands.errors(v)
        cur = np.stack([sliding, stuck, self._c_arm * v])
        if self._t is not None:
            assert self._prev is not None      # set together with self._t
            h = float(t) - self._t
            a, c = self._coeffs(h, positive=True)
            self._filt[:2] = a * self._filt[:2] + c * 0.5 * h * (self._prev[:2] + cur[:2])
            a, c = self._coeffs(h, positive=False)
            self._filt[2] = a * self._filt[2] + c * (cur[2] - self._prev[2])
        self._t, self._prev = float(t), cur
        bound = model_bound + self._filt[0] + self._filt[1] + np.abs(self._filt[2]) + self.margin
        outside = bool((np.abs(r) > bound).any())
        self._count = self._count + 1 if outside else 0
        detected = self._count >= self.min_samples
        link, conf = -1, 0.0
        if self.isolate and outside:
            m = link_misfits(self.robot, np.asarray(q, float)[None], r[None], bound[None])[0]
            self._m = m if self._m is None or self._count == 1 else np.maximum(self._m, m)
        elif not outside:
            self._m = None
        if self.isolate and detected and self._m is not None:
            best, confidence = decide(self.robot, self._m[None])
            link, conf = int(best[0]), float(confidence[0])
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
