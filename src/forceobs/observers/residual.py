"""The momentum residual's pieces (thesis 001, eq. 2.5-2.11; docs/observer.md): the model terms
``p = M qd`` and ``C^T qd - g`` over a log, the per-interval increments ``dy`` in N m s and the
first-order filter ``r_k+1 = a_k r_k + b_k dy_k`` (r in N m, gains in 1/s). Linear in ``dy``:
the sweeps superpose through them. :mod:`.momentum` builds the observer on them."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from forceobs.errors import InvalidParameter

if TYPE_CHECKING:
    from forceobs.friction.law import FrictionModel
    from forceobs.model.robot import Robot

METHODS = ("exact", "euler")
TORQUE_HOLDS = ("zoh", "linear")


def gains_vector(gain: float | np.ndarray | str, nv: int) -> np.ndarray:
    """Per-joint observer gains K in 1/s, shape (nv,); positive and finite (any other value,
    a string included, is an InvalidParameter naming it)."""
    try:
        K = np.asarray(gain, float)
    except (TypeError, ValueError):
        raise InvalidParameter("gain", gain, f"give a positive number or {nv} positive numbers "
                                             "(1/s), or 'auto' for estimate_residual") from None
    K = np.full(nv, float(K)) if K.ndim == 0 else K.copy()
    if K.shape != (nv,) or not np.isfinite(K).all() or (K <= 0).any():
        raise InvalidParameter("gain", gain,
                               f"give a positive number or {nv} positive numbers (1/s)")
    return K


def check_choice(name: str, value: str, choices: tuple[str, ...]) -> str:
    """``value`` if it is one of ``choices``, else an InvalidParameter naming them."""
    if value not in choices:
        raise InvalidParameter(name, value, f"use one of {', '.join(choices)}")
    return value


def integrate_torque(tau: np.ndarray, h: np.ndarray, torque_hold: str) -> np.ndarray:
    """``int tau dt`` over each interval, shape (N - 1, nv), for the hold ``zoh`` or ``linear``."""
    check_choice("torque_hold", torque_hold, TORQUE_HOLDS)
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
    """Per-interval increments ``dy_k`` of the residual's bracket, (N - 1, nv), in N m s.

    ``t`` in s (N,), ``v`` (N, nv) for the friction, ``tau`` in N m (N, nv); ``friction`` the
    observer compensates (or ``None``).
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
    """Factor ``f`` of the observer's step ``r_k+1 = r_k - f_k (y_k - r_k)``, intervals ``h`` in s.

    ``f = e^{-K h} - 1`` (``exact``) or ``-K h`` (``euler``), ``y_k = dy_k / h_k``; every path of
    the observer takes its step from here (docs/observer.md). ``h`` scalar: returns (nv,); (M,):
    returns (M, nv).
    """
    check_choice("method", method, METHODS)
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

    Linear in ``dy`` and ``r0``; ``h`` intervals in s (any spacing), ``gain`` K in 1/s. ``bound``:
    run ``|a|`` for ``a``, so with ``dy >= 0`` the result bounds ``|r|`` of any input within
    ``+-dy`` (``a < 0`` only for Euler with ``K h > 1``).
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
        self.method = check_choice("method", method, METHODS)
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
