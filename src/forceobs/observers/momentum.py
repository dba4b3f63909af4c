"""Generalized-momentum residual observer (thesis 001, eq. 2.5-2.11 and 3.3).

With ``p = M(q) qd`` and the equation of motion of DESIGN.md, ``dp/dt = tau + tau_ext - tau_f +
C(q, qd)^T qd - g(q)`` (eq. 2.5/3.3 with the slip ``C^T`` -> ``C^T qd`` fixed). The residual

    r(t) = K [ p(t) - p(0) - int_0^t (tau - tau_f + C^T qd - g + r) ds ]

obeys ``dr/dt = K (tau_ext - r)`` (eq. 2.11): a first-order low-pass of the external torque.

Discretisation. Over ``[t_k, t_k+1]`` (``h = t_k+1 - t_k``) the increment of the bracket without
``r`` is ``dy_k = p_k+1 - p_k - int (tau - tau_f + C^T qd - g) ds`` (``tau`` by its hold, the
state terms by the trapezoid). Taking ``tau_ext`` constant over the interval:

- ``exact``: ``r_k+1 = e^{-K h} r_k + (1 - e^{-K h}) dy_k / h`` -- stable for any ``K h``;
- ``euler`` (the thesis' forward Euler, App. A.1): ``r_k+1 = (1 - K h) r_k + K dy_k``, which
  diverges for ``K h > 2``.

The residual is linear in ``dy``, and ``dy`` is linear in the friction and inertial parameters:
:func:`momentum_increments` and :func:`filter_residual` are public so that the sensitivity sweeps
can superpose contributions instead of re-running the observer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ..errors import InvalidParameter, require_finite
from ..friction import FrictionModel, load_friction, with_deadband

if TYPE_CHECKING:
    from ..log import JointLog
    from ..robot import Robot

METHODS = ("exact", "euler")
TORQUE_HOLDS = ("zoh", "linear")

FrictionSpec = FrictionModel | str | Path | dict | None


def resolve_friction(robot: Robot, friction: FrictionSpec) -> FrictionModel | None:
    """The friction model an observer compensates: ``"robot"`` means the robot's preset."""
    return load_friction(friction, robot)


def gains_vector(gain: float | np.ndarray, nv: int) -> np.ndarray:
    """Per-joint observer gains K in 1/s, shape (nv,); positive and finite."""
    try:
        K = np.asarray(gain, float)
    except (TypeError, ValueError):
        raise InvalidParameter("gain", gain, f"give a positive number or {nv} positive numbers "
                                             "(1/s), or 'auto' for momentum_residual") from None
    K = np.full(nv, float(K)) if K.ndim == 0 else K.copy()
    if K.shape != (nv,) or not np.isfinite(K).all() or (K <= 0).any():
        raise InvalidParameter("gain", gain,
                               f"give a positive number or {nv} positive numbers (1/s)")
    return K


def _check_choice(name: str, value: str, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise InvalidParameter(name, value, f"use one of {', '.join(choices)}")
    return value


def integrate_torque(tau: np.ndarray, h: np.ndarray, torque_hold: str) -> np.ndarray:
    """``int tau dt`` over each interval, shape (N - 1, nv), for the hold ``zoh`` or ``linear``."""
    _check_choice("torque_hold", torque_hold, TORQUE_HOLDS)
    if torque_hold == "zoh":
        return tau[:-1] * h[:, None]
    return 0.5 * (tau[:-1] + tau[1:]) * h[:, None]


def trapezoid(w: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Trapezoidal integral of samples ``w (N, n)`` over each interval, shape (N - 1, n)."""
    return 0.5 * (w[:-1] + w[1:]) * h[:, None]


@dataclass
class MomentumTerms:
    """The model terms of the observer over a log (all shape (N, nv), N m or kg m^2/s).

    Attributes:
        p: Generalized momentum ``M(q) qd``.
        ctv: ``C(q, qd)^T qd``.
        g: Gravity torque ``g(q)``.
    """

    p: np.ndarray
    ctv: np.ndarray
    g: np.ndarray

    @classmethod
    def compute(cls, robot: Robot, q: np.ndarray, v: np.ndarray) -> MomentumTerms:
        """Evaluate the terms for a whole series with the batched dynamics."""
        dyn = robot.dynamics
        return cls(dyn.momentum_batch(q, v), dyn.coriolis_transpose_v_batch(q, v),
                   dyn.gravity_batch(q))


def momentum_increments(terms: MomentumTerms, t: np.ndarray, v: np.ndarray, tau: np.ndarray,
                        friction: FrictionModel | None, torque_hold: str = "zoh") -> np.ndarray:
    """Per-interval increments ``dy_k`` of the residual's bracket, shape (N - 1, nv), in N m s.

    Args:
        terms: Model terms over the log (:class:`MomentumTerms`).
        t: Time in s, (N,).
        v: Joint velocities, (N, nv) (for the friction model).
        tau: Actuator torques in N m, (N, nv).
        friction: Friction the observer compensates, or ``None``.
        torque_hold: ``zoh`` or ``linear``.
    """
    h = np.diff(t)
    w = terms.ctv - terms.g
    if friction is not None:
        w = w - friction.torque(v)
    return np.diff(terms.p, axis=0) - integrate_torque(tau, h, torque_hold) - trapezoid(w, h)


def filter_residual(dy: np.ndarray, h: np.ndarray, gain: np.ndarray, method: str = "exact",
                    r0: np.ndarray | None = None) -> np.ndarray:
    """Run the residual recursion over increments ``dy (N - 1, nv)``; returns ``r (N, nv)``.

    Linear in ``dy`` (and in ``r0``). ``h`` are the intervals in s, ``gain`` K per joint in 1/s.
    """
    from scipy.signal import lfilter  # imported here: scipy.signal costs ~1 s at start-up

    _check_choice("method", method, METHODS)
    n1, nv = dy.shape
    K = np.asarray(gain, float)
    r = np.empty((n1 + 1, nv))
    r[0] = 0.0 if r0 is None else r0
    if n1 == 0:
        return r
    uniform = np.allclose(h, h[0], rtol=1e-12, atol=0.0)
    if method == "exact":
        a = np.exp(-np.outer(h, K))                   # (N-1, nv)
        x = (1.0 - a) * dy / h[:, None]
    else:
        a = np.broadcast_to(1.0 - np.outer(h, K), dy.shape)
        x = K * dy
    if uniform:
        for j in range(nv):
            r[1:, j], _ = lfilter([1.0], [1.0, -a[0, j]], x[:, j], zi=[a[0, j] * r[0, j]])
    else:
        for k in range(n1):
            r[k + 1] = a[k] * r[k] + x[k]
    return r


def momentum_residual(robot: Robot, log: JointLog, *, gain: float | np.ndarray | str = 1000.0,
                      friction: FrictionSpec = "robot", method: str = "exact",
                      torque_hold: str = "zoh", terms: MomentumTerms | None = None,
                      deadband: float | np.ndarray = 0.0) -> np.ndarray:
    """Residual ``r (N, nv)`` in N m of the momentum observer over a whole log.

    Args:
        robot: The observer's model.
        log: Joint log (``t, q, v, tau``); validated against the robot.
        gain: Observer gain K in 1/s, one value or one per joint, or ``"auto"``: picked from the
            noise of the first seconds (:func:`forceobs.observers.gain.choose_gain`, 10 Hz;
            call it yourself for another bandwidth or stretch).
        friction: ``"robot"`` (the robot's preset), ``None``, a model, a preset name or a JSON path.
        deadband: No friction compensation for joints slower than this, rad/s (one value or
            per joint; 0 = off): Coulomb friction is undefined at standstill
            (:class:`~forceobs.friction.Deadband`).
        method: ``exact`` (exact first-order filter) or ``euler`` (thesis' forward Euler).
        torque_hold: ``zoh`` (``tau[k]`` held over ``[t_k, t_k+1)``) or ``linear``.
        terms: Precomputed :class:`MomentumTerms` for this log (reuse across gains).

    Returns:
        The residual, an estimate of ``tau_ext`` low-passed at K; ``r[0] = 0``.
    """
    log.validate(robot)
    _check_choice("method", method, METHODS)
    fr = with_deadband(resolve_friction(robot, friction), deadband)
    if isinstance(gain, str) and gain == "auto":
        from .gain import choose_gain

        gain = choose_gain(robot, log, friction=fr, torque_hold=torque_hold).gain
    K = gains_vector(gain, robot.nv)
    if terms is None:
        terms = MomentumTerms.compute(robot, log.q, log.v)
    dy = momentum_increments(terms, log.t, log.v, log.tau, fr, torque_hold)
    return filter_residual(dy, np.diff(log.t), K, method)


@dataclass
class MomentumObserver:
    """Streaming momentum observer: ``update(t, q, v, tau)`` returns the residual in N m.

    Gives the same numbers as :func:`momentum_residual` (to rounding) on the same samples. The
    first update seeds the observer (residual zero, no kick when the log starts while moving).

    Attributes:
        robot: The observer's model.
        gain: K in 1/s (scalar or per joint).
        friction: Friction spec as in :func:`momentum_residual`.
        method: ``exact`` or ``euler``.
        torque_hold: ``zoh`` or ``linear``.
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
        self._friction = with_deadband(resolve_friction(self.robot, self.friction), self.deadband)
        self._model = self.robot.model
        self._data = self._model.createData()
        self._nog = self._model.copy()
        self._nog.gravity = pin.Motion.Zero()
        self._nog_data = self._nog.createData()
        self._zero = np.zeros(self.robot.nv)
        self._shape_q, self._shape_v = (self.robot.nq,), (self.robot.nv,)
        self.reset()

    def reset(self) -> None:
        """Forget all samples; the next update seeds the observer again."""
        self.residual = np.zeros(self.robot.nv)
        self._t: float | None = None
        self._h = None

    def _coefficients(self, h: float) -> None:
        """Per-interval constants: r+ = a r + c (p+ - p) - ch tau_held - ch2 (w + w+)."""
        self._h = h
        if self.method == "exact":
            a = np.exp(-self._K * h)
            c = (1.0 - a) / h
        else:
            a = 1.0 - self._K * h
            c = self._K.copy()
        self._a, self._c, self._ch, self._ch2 = a, c, c * h, 0.5 * c * h

    def update(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Feed one sample; returns the residual (nv,) in N m at time ``t``.

        Raises:
            InvalidParameter: ``t`` does not increase, or a signal has the wrong size.
            LogError: A signal is not finite.
        """
        q = np.asarray(q, float)
        v = np.asarray(v, float)
        tau = np.asarray(tau, float)
        if q.shape != self._shape_q or v.shape != self._shape_v or tau.shape != self._shape_v:
            for name, x, shape in (("q", q, self._shape_q), ("v", v, self._shape_v),
                                   ("tau", tau, self._shape_v)):
                if x.shape != shape:
                    raise InvalidParameter(name, x.shape, f"needs shape {shape}")
        # the model terms of one sample: M v, C^T v - g (- tau_f)
        p = pin.rnea(self._nog, self._nog_data, q, self._zero, v)
        w = pin.computeCoriolisMatrix(self._model, self._data, q, v).T @ v
        w -= pin.computeGeneralizedGravity(self._model, self._data, q)
        if self._friction is not None:
            w -= self._friction.torque(v)
        # NaN/inf in q, v reach p or w; in tau, the dot product
        if not math.isfinite(p.dot(p) + w.dot(w) + tau.dot(tau)):
            for name, x in (("q", q), ("v", v), ("tau", tau)):
                require_finite(name, x[None])
        if self._t is not None:
            h = float(t) - self._t
            if not h > 0:
                raise InvalidParameter("t", t, f"must increase (previous sample at {self._t})")
            if h != self._h:
                self._coefficients(h)
            held = self._tau if self.torque_hold == "zoh" else 0.5 * (self._tau + tau)
            r = self._a * self.residual
            r += self._c * (p - self._p)
            r -= self._ch * held
            r -= self._ch2 * (self._w + w)
            self.residual = r
        self._t, self._p, self._w, self._tau = float(t), p, w, tau.copy()
        return self.residual.copy()
