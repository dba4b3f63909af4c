"""Generalized-momentum residual observer (thesis 001, eq. 2.5-2.11 and 3.3).

With ``p = M(q) qd`` and the equation of motion of docs/design.md, ``dp/dt = tau + tau_ext - tau_f +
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

from forceobs.errors import InvalidParameter, require_finite
from forceobs.friction.law import FrictionModel, with_deadband
from forceobs.friction.presets import load_friction
from forceobs.model.dynamics import SampleTerms

if TYPE_CHECKING:
    from forceobs.io.log import JointLog
    from forceobs.model.robot import Robot

METHODS = ("exact", "euler")
TORQUE_HOLDS = ("zoh", "linear")

FrictionSpec = FrictionModel | str | Path | dict | None




def gains_vector(gain: float | np.ndarray | str, nv: int) -> np.ndarray:
    """Per-joint observer gains K in 1/s, shape (nv,); positive and finite (any other value,
    a string included, is an InvalidParameter naming it)."""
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
    """The model terms of the observer over a log (both shape (N, nv)).

    Attributes:
        p: Generalized momentum ``M(q) qd`` in kg m^2/s.
        w: ``C(q, qd)^T qd - g(q)`` in N m (Coriolis-transpose term minus gravity).
    """

    p: np.ndarray
    w: np.ndarray

    @classmethod
    def compute(cls, robot: Robot, q: np.ndarray, v: np.ndarray) -> MomentumTerms:
        """Evaluate the terms for a whole series with the batched dynamics (O(N nv) memory)."""
        return cls(*robot.dynamics.momentum_terms_batch(q, v))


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
    w = terms.w
    if friction is not None:
        w = w - friction.torque(v)
    return np.diff(terms.p, axis=0) - integrate_torque(tau, h, torque_hold) - trapezoid(w, h)


_SCAN_BLOCK = 32


def first_order_scan(a: np.ndarray, x: np.ndarray, r0: np.ndarray) -> np.ndarray:
    """``r[k+1] = a[k] r[k] + x[k]`` for ``a, x (n, m)`` with per-sample coefficients.

    Vectorised (no loop over samples): blocks of 32 samples are composed by recursive doubling,
    ``(a2, x2) o (a1, x1) = (a2 a1, a2 x1 + x2)``, and the states at the block starts by the same
    recursion one level up. Products of decaying coefficients underflow to 0, which is exact for
    the terms they weight; a diverging recursion (forward Euler with ``K h > 2``) ends in inf/NaN.

    Returns:
        ``r (n + 1, m)`` with ``r[0] = r0``.
    """
    n, m = x.shape
    r = np.empty((n + 1, m))
    r[0] = r0
    if n <= _SCAN_BLOCK:
        s = np.array(r[0])
        for k in range(n):
            s = a[k] * s + x[k]
            r[k + 1] = s
        return r
    L = _SCAN_BLOCK
    nb = -(-n // L)
    A = np.empty((nb * L, m))
    X = np.empty((nb * L, m))
    A[:n], X[:n] = a, x
    A[n:], X[n:] = 1.0, 0.0
    A, X = A.reshape(nb, L, m), X.reshape(nb, L, m)
    tmp = np.empty((nb, L, m))
    with np.errstate(over="ignore", invalid="ignore", under="ignore"):
        d = 1
        while d < L:
            t = tmp[:, d:]
            np.multiply(A[:, d:], X[:, :-d], out=t)
            X[:, d:] += t
            np.multiply(A[:, d:], A[:, :-d], out=t)
            A[:, d:] = t
            d *= 2
        c = first_order_scan(A[:, -1], X[:, -1], r[0])      # state at each block's start
        A *= c[:-1, None, :]
        X += A
    r[1:] = X.reshape(nb * L, m)[:n]
    return r


def interval_factor(gain: np.ndarray, h: float | np.ndarray, method: str = "exact") -> np.ndarray:
    """The observer's filter over sample intervals ``h`` (s): the factor ``f`` of its one step

        r_k+1 = r_k - f_k (y_k - r_k),    f = e^{-K h} - 1 (``exact``) or -K h (``euler``),

    with ``y_k = dy_k / h_k`` the mean torque mismatch over the interval (docs/observer.md,
    "Discretisation"). Every path of the observer (batch, stream, the inertia parts, the bounds)
    takes its step from here.

    Args:
        gain: K in 1/s, (nv,).
        h: One interval (scalar: returns (nv,)) or intervals (M,) (returns (M, nv)), in s.
        method: ``exact`` or ``euler``.
    """
    _check_choice("method", method, METHODS)
    kh = np.multiply.outer(np.asarray(h, float), np.asarray(gain, float))
    return np.expm1(-kh) if method == "exact" else -kh


def filter_coefficients(h: np.ndarray, gain: np.ndarray, method: str = "exact"
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Per-interval ``a (N - 1, nv)`` and ``b`` with ``r_k+1 = a_k r_k + b_k dy_k``: the step of
    :func:`interval_factor` as ``a = 1 + f``, ``b = -f / h`` (``e^{-K h}`` and
    ``(1 - e^{-K h}) / h``, or ``1 - K h`` and ``K``)."""
    h = np.asarray(h, float)
    f = interval_factor(gain, h, method)
    return 1.0 + f, -f / h[:, None]


def filter_residual(dy: np.ndarray, h: np.ndarray, gain: np.ndarray, method: str = "exact",
                    r0: np.ndarray | None = None, *, bound: bool = False) -> np.ndarray:
    """Run the residual recursion over increments ``dy (N - 1, nv)``; returns ``r (N, nv)``.

    Linear in ``dy`` (and in ``r0``). ``h`` are the intervals in s (uniform or not: the same
    vectorised recursion, :func:`first_order_scan`), ``gain`` K per joint in 1/s.

    Args:
        bound: Run ``|a|`` for ``a``: with ``dy >= 0`` the result bounds ``|r|`` of any input
            within ``+-dy`` (``b > 0`` always; ``a < 0`` only for forward Euler with
            ``K h > 1``, where the impulse response alternates in sign).
    """
    a, b = filter_coefficients(h, gain, method)
    if bound:
        a = np.abs(a)
    r0 = np.zeros(dy.shape[1]) if r0 is None else np.asarray(r0, float)
    return first_order_scan(a, b * dy, r0)


class FilterStep:
    """The observer's filter one sample interval at a time (the streaming paths).

    ``step(r, y)`` is ``r - f (y - r)`` with ``f`` of :func:`interval_factor` for the interval
    last given to :meth:`interval`; ``y`` may be (nv,) or stacked (..., nv). A step within 1e-12
    of the last one reuses its factor (clock rounding). A gain that is one number keeps ``f`` in
    a 0-d array (an array times a 0-d array is 1.5x faster than times an (nv,) one).

    Args:
        gain: K in 1/s, (nv,).
        method: ``exact`` or ``euler``.
    """

    def __init__(self, gain: np.ndarray, method: str = "exact") -> None:
        self.K = np.asarray(gain, float)
        self.method = _check_choice("method", method, METHODS)
        self._gain0 = float(self.K[0]) if np.all(self.K == self.K[0]) else None
        self._exact = method == "exact"
        self.h = -1.0
        self.inv_h = np.array(0.0)
        self.f = np.array(0.0) if self._gain0 is not None else np.zeros(len(self.K))

    def interval(self, h: float) -> None:
        """Set the interval ``h`` in s of the next steps (kept when within 1e-12 of the last)."""
        if abs(h - self.h) <= 1e-12 * h:
            return
        self.h = h
        self.inv_h[()] = 1.0 / h
        if self._gain0 is not None:
            k = self._gain0 * h
            self.f[()] = math.expm1(-k) if self._exact else -k
        else:
            self.f = interval_factor(self.K, h, self.method)

    def step(self, r: np.ndarray, y: np.ndarray) -> np.ndarray:
        """``r+ = r - f (y - r)`` (a new array; ``y`` is overwritten)."""
        y -= r
        y *= self.f
        return r - y

    def bound_step(self, r: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The step of :func:`filter_residual` with ``bound=True``: ``|1 + f| r - f y``."""
        return np.abs(1.0 + self.f) * r - self.f * y


CHUNK = 65536     # samples per chunk of the batch observer: memory O(CHUNK nv) beyond the log


def iter_residual(robot: Robot, log: JointLog, *, gain: float | np.ndarray | str = 1000.0,
                  friction: FrictionSpec = "robot", method: str = "exact",
                  torque_hold: str = "zoh", chunk: int | None = None,
                  deadband: float | np.ndarray = 0.0):
    """The batch residual in consecutive chunks: yields ``(start, r)``, ``r`` the rows of samples
    ``start .. start + len(r) - 1``.

    The same numbers as :func:`momentum_residual` (which concatenates them); the model terms,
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
            (:class:`~forceobs.friction.law.Deadband`).
        method: ``exact`` (exact first-order filter) or ``euler`` (thesis' forward Euler).
        torque_hold: ``zoh`` (``tau[k]`` held over ``[t_k, t_k+1)``) or ``linear``.
        terms: Precomputed :class:`MomentumTerms` for this log (reuse across gains).

    Returns:
        The residual, an estimate of ``tau_ext`` low-passed at K; ``r[0] = 0``.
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

    The terms of a sample (``p``, ``C^T v - g``) come from
    :class:`~forceobs.model.dynamics.SampleTerms` (exact ``C^T v``), the filter step from
    :class:`FilterStep`; the batch :func:`momentum_residual` takes ``C^T v`` by a directional
    derivative (error ~1e-10 relative, docs/observer.md), so the two agree to ~1e-9 of the
    residual's scale. A new sample interval costs two scalar operations (``e^{-K h} - 1`` and
    ``1 / h``): jittered clocks run at the speed of uniform ones. The first update seeds the
    observer (residual zero, no kick when the log starts while moving). The model is read at
    construction and by :meth:`reset`: after an in-place change of the robot's parameters call
    ``reset()``.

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
