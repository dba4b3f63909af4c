"""Generalized-momentum residual observer (thesis 001, eq. 2.5-2.11 and 3.3; docs/observer.md).

``r = K [p - p(0) - int (tau - tau_f + C^T qd - g + r) ds]`` obeys ``dr/dt = K (tau_ext - r)``
(eq. 2.11; eq. 2.5/3.3 with the slip ``C^T`` -> ``C^T qd`` fixed). Discretisations ``exact`` and
``euler`` (App. A.1, diverges for ``K h > 2``). :func:`momentum_increments` and
:func:`filter_residual` are public so that the sensitivity sweeps can superpose contributions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from forceobs.errors import InvalidParameter, require_finite
from forceobs.friction.law import FrictionModel, with_deadband
from forceobs.friction.presets import load_friction
from forceobs.model.dynamics import SampleTerms
from forceobs.observers.residual import (
    METHODS,
    TORQUE_HOLDS,
    FilterStep,
    MomentumTerms,
    filter_residual,
    gains_vector,
    momentum_increments,
)
from forceobs.observers.residual import check_choice as _check_choice

if TYPE_CHECKING:
    from forceobs.io.log import JointLog
    from forceobs.model.robot import Robot

FrictionSpec = FrictionModel | str | Path | dict | None




CHUNK = 65536     # samples per chunk of the batch observer: memory O(CHUNK nv) beyond the log


def iter_residual(robot: Robot, log: JointLog, *, gain: float | np.ndarray | str = 1000.0,
                  friction: FrictionSpec = "robot", method: str = "exact",
                  torque_hold: str = "zoh", chunk: int | None = None,
                  deadband: float | np.ndarray = 0.0):
    """The batch residual in consecutive chunks: yields ``(start, r)``, ``r`` the rows of samples
    ``start .. start + len(r) - 1``.

    The same numbers as :func:`estimate_residual` (which concatenates them); the model terms,
    increments and filter state live one chunk at a time, so a long log costs O(chunk nv)
    memory beyond itself. The log and the settings are checked when called (not on the first
    chunk).
    """
    K, fr = _batch_setup(robot, log, gain, friction, deadband, method, torque_hold)
    chunk = CHUNK if chunk is None else chunk
    if int(chunk) < 2:
        raise InvalidParameter("chunk", chunk, "needs at least 2 samples")
    return _chunks(robot, log, K, fr, method, torque_hold, int(chunk))


def _batch_setup(robot: Robot, log: JointLog, gain: float | np.ndarray | str,
                 friction: FrictionSpec, deadband: float | np.ndarray, method: str,
                 torque_hold: str) -> tuple[np.ndarray, FrictionModel | None]:
    """Checks and settings shared by the batch paths: the gains K per joint and the friction
    the observer compensates (with its deadband; ``gain="auto"`` chosen from the log)."""
    log.validate(robot)
    _check_choice("method", method, METHODS)
    _check_choice("torque_hold", torque_hold, TORQUE_HOLDS)
    fr = with_deadband(load_friction(friction, robot), deadband)
    if isinstance(gain, str) and gain == "auto":
        from forceobs.observers.gain import choose_gain

        gain = choose_gain(robot, log, friction=fr, torque_hold=torque_hold).gain
    return gains_vector(gain, robot.nv), fr


def _chunks(robot: Robot, log: JointLog, K: np.ndarray, fr: FrictionModel | None, method: str,
            torque_hold: str, chunk: int):
    n = len(log)
    r_last = np.zeros(robot.nv)
    start = 0
    while True:
        stop = min(n, start + chunk)               # samples start..stop-1, one shared at the seam
        sl = slice(start, stop)
        terms = MomentumTerms.compute(robot, log.q[sl], log.v[sl])
        dy = momentum_increments(terms, log.t[sl], log.v[sl], log.tau[sl], fr, torque_hold)
        r = filter_residual(dy, np.diff(log.t[sl]), K, method, r_last)
        yield (0, r) if start == 0 else (start + 1, r[1:])
        r_last = r[-1]
        if stop >= n:
            break
        start = stop - 1


def estimate_residual(robot: Robot, log: JointLog, *, gain: float | np.ndarray | str = 1000.0,
                      friction: FrictionSpec = "robot", method: str = "exact",
                      torque_hold: str = "zoh", terms: MomentumTerms | None = None,
                      deadband: float | np.ndarray = 0.0) -> np.ndarray:
    """Residual ``r (N, nv)`` in N m over a whole log: ``tau_ext`` low-passed at K, ``r[0] = 0``.

    Args:
        gain: K in 1/s (scalar or per joint) or ``"auto"`` (:func:`~.gain.choose_gain`, 10 Hz).
        friction: ``"robot"`` (the robot's preset), ``None``, a model, a preset name or a JSON path.
        deadband: No friction compensation for joints slower than this, rad/s (0 = off).
        method: ``exact`` or ``euler``; ``torque_hold``: ``zoh`` (``tau[k]`` over
            ``[t_k, t_k+1)``) or ``linear``.
        terms: Precomputed :class:`MomentumTerms` for this log (reuse across gains).
    """
    if terms is None:
        parts = [r for _, r in iter_residual(robot, log, gain=gain, friction=friction,
                                             method=method, torque_hold=torque_hold,
                                             deadband=deadband)]
        return parts[0] if len(parts) == 1 else np.concatenate(parts)
    K, fr = _batch_setup(robot, log, gain, friction, deadband, method, torque_hold)
    dy = momentum_increments(terms, log.t, log.v, log.tau, fr, torque_hold)
    return filter_residual(dy, np.diff(log.t), K, method)


@dataclass
class MomentumObserver:
    """Streaming momentum observer: ``update(t, q, v, tau)`` returns the residual in N m.

    Agrees with :func:`estimate_residual` to ~1e-9 of the residual's scale (docs/observer.md). The
    first update seeds it (residual zero). The model is read at construction and by :meth:`reset`:
    after an in-place change of the robot's parameters call ``reset()``.

    Attributes:
        gain: K in 1/s (scalar or per joint).
        friction, method, torque_hold: As in :func:`estimate_residual`.
        deadband: No friction compensation below this velocity, rad/s (0 = off).
    """

    robot: Robot
    gain: float | np.ndarray = 1000.0
    friction: Any = "robot"
    method: str = "exact"
    torque_hold: str = "zoh"
    deadband: float | np.ndarray = 0.0

    def __post_init__(self) -> None:
        self._K = gains_vector(self.gain, self.robot.nv)
        _check_choice("method", self.method, METHODS)
        _check_choice("torque_hold", self.torque_hold, TORQUE_HOLDS)
        self._friction = with_deadband(load_friction(self.friction, self.robot),
                                       self.deadband)
        self._zoh = self.torque_hold == "zoh"
        self._ones = np.ones(self.robot.nv)
        self._halves = np.full(self.robot.nv, 0.5)
        self._shape_q, self._shape_v = (self.robot.nq,), (self.robot.nv,)
        self.reset()

    def reset(self) -> None:
        """Forget all samples (the next update seeds the observer again) and re-read the model."""
        self._terms = SampleTerms(self.robot.model)
        self._filter = FilterStep(self._K, self.method)
        self.residual = np.zeros(self.robot.nv)
        self._t: float | None = None
        # the previous sample's p and what it leaves to the next interval (read once _t is set)
        self._p = np.zeros(self.robot.nv)
        self._carry = np.zeros(self.robot.nv)

    def update(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Feed one sample; returns the residual (nv,) in N m at time ``t`` (a new array).

        Raises:
            InvalidParameter: ``t`` does not increase, or a signal has the wrong size.
            LogError: A signal is not finite.
        """
        q = np.asarray(q, float)
        v = np.asarray(v, float)
        tau = np.asarray(tau, float)             # not kept: it only enters new arrays
        if q.shape != self._shape_q or v.shape != self._shape_v or tau.shape != self._shape_v:
            for name, x, shape in (("q", q, self._shape_q), ("v", v, self._shape_v),
                                   ("tau", tau, self._shape_v)):
                if x.shape != shape:
                    raise InvalidParameter(name, x.shape, f"needs shape {shape}")
        t = float(t)
        p, w = self._terms(q, v)                  # p = M v, w = C^T v - g (new arrays)
        if self._friction is not None:
            w -= self._friction.torque(v)
        # the interval's w (and tau, linear hold) by the trapezoid: half at each end; a zoh
        # tau is the left end's alone
        half = w
        if not self._zoh:
            half += tau
        half *= self._halves
        if self._t is None:
            if not math.isfinite(float(p.dot(self._ones)) + float(half.dot(self._ones))
                                 + float(tau.dot(self._ones))):
                self._not_finite(q, v, tau)
            r = np.zeros(self.robot.nv)
        else:
            h = t - self._t
            if not h > 0:
                raise InvalidParameter("t", t, f"must increase (previous sample at {self._t})")
            # the filter's step on y = (p+ - p) / h - tau_held - (w + w+) / 2
            flt = self._filter
            if abs(h - flt.h) > 1e-12 * h:            # else clock rounding: keep the factor
                flt.interval(h)
            y = p - self._p
            y *= flt.inv_h
            y -= self._carry
            y -= half
            r = flt.step(self.residual, y)
        carry = half + tau if self._zoh else half
        if self._t is not None:
            # NaN/inf in q, v reach p or w, so r; in tau, the carry (sums with ones, added as
            # Python floats: numpy warns on inf - inf, and r . carry on 0 x inf, before the error)
            if not math.isfinite(float(r.dot(self._ones)) + float(carry.dot(self._ones))):
                self._not_finite(q, v, tau)
        self._carry = carry
        self.residual = r
        self._t, self._p = t, p
        return r.copy()

    @staticmethod
    def _not_finite(q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> None:
        for name, x in (("q", q), ("v", v), ("tau", tau)):
            require_finite(name, x[None])
        raise InvalidParameter("sample", "q, v, tau", "gives non-finite dynamics terms; check "
                               "the values against the robot's limits")
