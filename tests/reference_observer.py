"""An independent momentum observer for the tests, written from docs/observer.md alone.

The terms come from plain Pinocchio calls a sample at a time (``p = crba(q) v``,
``w = computeCoriolisMatrix(q, v)^T v - g(q)``, no forceobs code), and the filter is the
recursion of the "Discretisation" table written out as a Python loop:

    dy_k   = p_k+1 - p_k - int tau dt - (w_k + w_k+1) h / 2        (w: C^T v - g - tau_f)
    exact:   r_k+1 = e^{-K h} r_k + (1 - e^{-K h}) dy_k / h
    euler:   r_k+1 = (1 - K h) r_k + K dy_k

with ``int tau dt = h tau_k`` (zoh) or the trapezoid (linear). ``absolute=True`` runs ``|a|`` in
place of ``a`` (the bound of an input within ``+-dy``, docs/detection.md). The product has one
implementation of all this (``forceobs.observers.momentum``); this one exists only to check it.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin


def exact_terms(model: pin.Model, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``p = M(q) v`` and ``w = C(q, v)^T v - g(q)`` per sample, (N, nv) each."""
    data = model.createData()
    p = np.empty((len(q), model.nv))
    w = np.empty((len(q), model.nv))
    for k in range(len(q)):
        M = pin.crba(model, data, q[k])
        M = np.triu(M) + np.triu(M, 1).T
        p[k] = M @ v[k]
        C = pin.computeCoriolisMatrix(model, data, q[k], v[k])
        w[k] = C.T @ v[k] - pin.computeGeneralizedGravity(model, data, q[k])
    return p, w


def filter_loop(t: np.ndarray, p: np.ndarray, w: np.ndarray, tau: np.ndarray | None,
                gain: float | np.ndarray, method: str = "exact", hold: str = "zoh",
                r0: np.ndarray | None = None, absolute: bool = False) -> np.ndarray:
    """The residual ``r (N, n)`` of terms ``p, w (N, n)`` and torque ``tau`` (None: zero)."""
    n = p.shape[1]
    K = np.broadcast_to(np.asarray(gain, float), (n,))
    r = np.zeros((len(t), n))
    if r0 is not None:
        r[0] = r0
    for k in range(len(t) - 1):
        h = float(t[k + 1] - t[k])
        if tau is None:
            held = np.zeros(n)
        elif hold == "zoh":
            held = tau[k] * h
        else:
            held = 0.5 * (tau[k] + tau[k + 1]) * h
        dy = p[k + 1] - p[k] - held - 0.5 * (w[k] + w[k + 1]) * h
        for j in range(n):
            if method == "exact":
                a = math.exp(-K[j] * h)
                b = (1.0 - a) / h
            else:
                a = 1.0 - K[j] * h
                b = K[j]
            if absolute:
                a = abs(a)
            r[k + 1, j] = a * r[k, j] + b * dy[j]
    return r


def residual(model: pin.Model, t: np.ndarray, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
             gain: float | np.ndarray, tau_f: np.ndarray | None = None, method: str = "exact",
             hold: str = "zoh") -> np.ndarray:
    """The observer's residual over a log, ``tau_f (N, nv)`` the compensated friction."""
    p, w = exact_terms(model, q, v)
    if tau_f is not None:
        w = w - tau_f
    return filter_loop(t, p, w, tau, gain, method, hold)


def only_part(model: pin.Model, joint: int, params: np.ndarray) -> pin.Model:
    """A copy of ``model`` whose only inertia is ``params`` ([m, m c, I]) on ``joint``'s body
    (no rotor inertias): the model of one inertia part alone."""
    m = model.copy()
    for jid in range(m.njoints):
        m.inertias[jid] = pin.Inertia.Zero()
    m.inertias[joint] = pin.Inertia.FromDynamicParameters(np.asarray(params, float))
    m.armature = np.zeros(m.nv)
    m.rotorInertia = np.zeros(m.nv)
    return m


def part_response(model: pin.Model, part, t: np.ndarray, q: np.ndarray, v: np.ndarray,
                  gain: float | np.ndarray, method: str = "exact") -> np.ndarray:
    """The observer's residual on the model holding ``part`` alone, no torque, no friction."""
    p, w = exact_terms(only_part(model, int(part.joint), part.params), q, v)
    return filter_loop(t, p, w, None, gain, method)
