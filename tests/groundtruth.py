"""Independent ground truth for the tests: a small RK4 forward simulation written with plain
Pinocchio calls (ABA and frame Jacobians), not with forceobs' observer or simulator code.

The external wrench acts at a frame, expressed in LOCAL_WORLD_ALIGNED; the torque is held
(zero-order hold) over each control interval, as a controller applies it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

Torque = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


def simulate_rk4(model: pin.Model, q0: np.ndarray, torque: Torque,
                 *, duration: float, control_dt: float, substeps: int,
                 frame_id: int | None = None, wrench: np.ndarray | None = None,
                 friction: Callable[[np.ndarray], np.ndarray] | None = None
                 ) -> dict[str, np.ndarray]:
    """Simulate ``M qdd + C qd + g = tau + J^T w - tau_f(qd)``; log at the control rate.

    Returns arrays t, q, v, tau (held torque of each interval) and tau_ext (J^T w at the sample).
    """
    data = model.createData()
    nv = model.nv
    h = control_dt / substeps
    w = np.zeros(6) if wrench is None else np.asarray(wrench, float)

    def ext(q: np.ndarray) -> np.ndarray:
        if frame_id is None:
            return np.zeros(nv)
        J = pin.computeFrameJacobian(model, data, q, frame_id, pin.LOCAL_WORLD_ALIGNED)
        return J.T @ w

    def acc(q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        f = np.zeros(nv) if friction is None else friction(v)
        return pin.aba(model, data, q, v, tau + ext(q) - f)

    n = int(round(duration / control_dt)) + 1
    out = {k: [] for k in ("t", "q", "v", "tau", "tau_ext")}
    q, v = np.array(q0, float), np.zeros(nv)
    for k in range(n):
        t = k * control_dt
        tau = np.asarray(torque(t, q, v), float)
        for key, val in (("t", t), ("q", q.copy()), ("v", v.copy()), ("tau", tau),
                         ("tau_ext", ext(q))):
            out[key].append(val)
        for _ in range(substeps):
            k1q, k1v = v, acc(q, v, tau)
            q2 = pin.integrate(model, q, 0.5 * h * k1q)
            v2 = v + 0.5 * h * k1v
            k2q, k2v = v2, acc(q2, v2, tau)
            q3 = pin.integrate(model, q, 0.5 * h * k2q)
            v3 = v + 0.5 * h * k2v
            k3q, k3v = v3, acc(q3, v3, tau)
            q4 = pin.integrate(model, q, h * k3q)
            v4 = v + h * k3v
            k4q, k4v = v4, acc(q4, v4, tau)
            q = pin.integrate(model, q, h / 6.0 * (k1q + 2 * k2q + 2 * k3q + k4q))
            v = v + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return {k: np.array(val) for k, val in out.items()}


def moving_torque(model: pin.Model, amplitude: float = 0.4, freq: float = 0.7,
                  settle: bool = False):
    """Computed-torque tracking of smooth joint sinusoids (amplitude in rad about the start).

    The torque depends only on the sampled state, so it is held exactly over each interval.
    With ``settle`` the reference stops after half a period (at rest, 2 amplitudes away) and the
    arm comes to rest.
    """
    data = model.createData()
    sense = np.where(np.arange(model.nv) % 2, -1.0, 1.0) * (1.0 + 0.1 * np.arange(model.nv))
    w = 2 * np.pi * freq
    q_start: list[np.ndarray] = []

    def torque(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        if not q_start:
            q_start.append(q.copy())
        if settle:
            t = min(t, 0.5 / freq)
        # starts at rest on the reference: q_d = q0 + A (1 - cos w t)
        qd = pin.integrate(model, q_start[0], amplitude * sense * (1.0 - np.cos(w * t)))
        vd = amplitude * sense * w * np.sin(w * t)
        ad = amplitude * sense * w * w * np.cos(w * t)
        e = pin.difference(model, q, qd)
        return pin.rnea(model, data, q, v, ad + 100.0 * e + 20.0 * (vd - v))
    return torque


#: The ulna7 excitation of the identification tests: per joint two or three sines (Hz), their
#: amplitudes (rad, the k-th harmonic divided by k) and the posture they swing about.
ULNA7_HZ = np.array([[0.5, 0.9, 1.4], [0.7, 1.3, 0.4], [0.6, 1.1, 1.7], [0.8, 1.7, 0.3],
                     [0.9, 1.5, 0.5], [1.1, 1.9, 0.6], [1.2, 2.1, 0.45]])
ULNA7_POSTURE = np.array([0, 0.3, 0, 0.8, 0, 0.4, 0])


def sum_of_sines(seconds: float, hz: np.ndarray, amp: np.ndarray, offset: np.ndarray,
                 phase: float = 0.0, dt: float = 1e-3):
    """``t, q, v, a`` of ``q_j = offset_j + sum_k amp_j / (k + 1) sin(2 pi hz_jk t + phase
    (k + 1))`` sampled every ``dt`` s over ``seconds``, with its exact derivatives."""
    t = np.arange(0, seconds, dt)
    w = 2 * np.pi * np.asarray(hz, float)
    q = np.zeros((len(t), len(amp)))
    v = np.zeros_like(q)
    a = np.zeros_like(q)
    for k in range(w.shape[1]):
        arg = w[:, k][None, :] * t[:, None] + phase * (k + 1)
        q += amp / (k + 1) * np.sin(arg)
        v += amp / (k + 1) * w[:, k] * np.cos(arg)
        a -= amp / (k + 1) * w[:, k] ** 2 * np.sin(arg)
    return t, q + offset, v, a


#: Posture and motion of the ulna7 contact tests (every joint 0.2 rad at 0.5 Hz about it).
ULNA7_Q0 = np.array([0.3, 0.5, 0.2, -1.0, 0.3, 0.6, 0.0])
ULNA7_MOTION = {"amplitude": 0.2, "frequency": 0.5}
