"""Acceleration-free friction identification from window-integrated momentum (docs/friction.md).

Per contact-free window and joint (thesis 001, eq. 2.5/3.3), in N m s:
``p(t_b) - p(t_a) - int (tau + C^T qd - g) dt = -Fc int s(qd) dt - Fv (q(t_b) - q(t_a)) - F0
(t_b - t_a)``, the left side from :func:`forceobs.observers.momentum_increments`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from forceobs.errors import InvalidParameter, LogError
from forceobs.friction.law import CoulombViscous, coulomb_viscous_columns
from forceobs.identification.fit import FrictionFit, assemble_fit
from forceobs.identification.friction_id import MIN_SAMPLES, scale_spec
from forceobs.identification.lsq_stats import bounded_fit

if TYPE_CHECKING:
    from forceobs.io.log import JointLog
    from forceobs.model.robot import Robot


def identify_friction_momentum(robot: Robot, log: JointLog, *, window: float = 0.1,
                               offset: bool = True, v_min: float = 0.05,
                               confidence: float = 0.95,
                               torque_hold: str = "zoh", hac_lags: int = 2,
                               velocity_scale: float | str = "robot") -> FrictionFit:
    """Identify Coulomb, viscous (and offset) friction by window-integrated momentum.

    Args:
        robot: The robot model (its URDF inertias are trusted).
        log: Contact-free ``t, q, v, tau``; windows touching ``log.contact`` are left out.
        window: Window length in s (rows of the regression).
        v_min: Leave out a joint's window where it is slower than this (rad/s) anywhere (stiction).
        torque_hold: ``zoh`` (``tau[k]`` held over ``[t_k, t_k+1)``) or ``linear``.
        hac_lags: Newey-West lags in windows.
        velocity_scale: ``"robot"`` or rad/s (not ``"fit"``), as in ``identify_friction``.

    Returns:
        A :class:`~forceobs.identification.fit.FrictionFit` (``samples`` counts windows).

    Raises:
        LogError: The log is too short for a handful of windows, NaN, or never moves.
    """
    from forceobs.observers.momentum import MomentumTerms, momentum_increments
    from forceobs.observers.residual import trapezoid

    log.validate(robot)
    spec = scale_spec(robot, velocity_scale, "coulomb-viscous")
    if isinstance(spec, str):  # "fit"
        raise InvalidParameter("velocity_scale", spec, "is not fitted by the momentum method; "
                               "use the acceleration method or give a number in rad/s")
    vs = spec
    if not (np.isfinite(window) and window > 0):
        raise InvalidParameter("window", window, "must be a positive duration in s")
    t = log.t
    h = np.diff(t)
    if window < float(np.median(h)):     # empty windows, and t_span / window edges in memory
        raise InvalidParameter("window", window, f"is shorter than the log's sample period "
                               f"{float(np.median(h)):.3g} s; give a window of several samples "
                               "(0.1 s)")
    edges = np.searchsorted(t, np.arange(t[0], t[-1] + 1e-12, window))
    edges = np.unique(np.append(edges, len(t) - 1))
    if len(edges) - 1 < MIN_SAMPLES // 3:
        raise LogError(f"{t[-1] - t[0]:.3g} s gives only {len(edges) - 1} windows of {window} s; "
                       "record a longer log or shorten --window", column="t")
    if not (np.abs(log.v) > 1e-3).any():
        raise LogError("the robot never moves; friction needs motion (forceobs excite)", column="v")
    terms = MomentumTerms.compute(robot, log.q, log.v)
    dy = momentum_increments(terms, t, log.v, log.tau, None, torque_hold)  # (N-1, nv)
    cols = coulomb_viscous_columns(log.v.ravel(), vs, offset=False).reshape(*log.v.shape, 2)
    sgn, vel = trapezoid(cols[..., 0], h), trapezoid(cols[..., 1], h)
    starts, stops = edges[:-1], edges[1:]
    csum = lambda a: np.vstack([np.zeros((1, a.shape[1])), np.cumsum(a, axis=0)])  # noqa: E731
    Y, S, V = csum(dy), csum(sgn), csum(vel)
    y = -(Y[stops] - Y[starts])  # int tau_f over each window, (W, nv)
    s_int = S[stops] - S[starts]
    v_int = V[stops] - V[starts]
    T = (t[stops] - t[starts])
    keep = np.ones(len(starts), bool)
    if log.contact is not None:
        c = np.concatenate([[0], np.cumsum(log.contact.astype(int))])
        keep &= (c[stops + 1] - c[starts]) == 0
    nv = robot.nv
    p = 3 if offset else 2
    est = np.zeros((nv, 3))
    se = np.zeros((nv, 3))
    rms = np.zeros(nv)
    covs = []
    slow = np.abs(log.v) <= v_min
    c_slow = np.vstack([np.zeros((1, nv), int), np.cumsum(slow, axis=0)])
    moving = (c_slow[stops + 1] - c_slow[starts]) == 0  # (W, nv)
    used = keep[:, None] & moving
    few = [robot.dof_names[j] for j in range(nv) if used[:, j].sum() < max(p + 2, 8)]
    if few:
        raise LogError(f"joints {few} have too few {window} s windows moving faster than "
                       f"v_min={v_min} rad/s; move them more (forceobs excite)", column="v")
    for j in range(nv):
        kj = used[:, j]
        A = np.column_stack([s_int[:, j], v_int[:, j]] + ([T] if offset else []))[kj]
        b = y[kj, j]
        x, e, cov = bounded_fit(A, b, np.ones(len(b), bool), lags=hac_lags)
        assert cov is not None
        covs.append(cov)
        est[j, :p] = x
        se[j, :p] = np.sqrt(np.clip(np.diag(cov), 0, None))
        rms[j] = float(np.sqrt(np.mean((e / T[kj]) ** 2)))  # as a mean torque, N m
    model = CoulombViscous(robot.dof_names, est[:, 0], est[:, 1], est[:, 2], velocity_scale=vs)
    vrange = np.column_stack([log.v.min(0), log.v.max(0)])
    fit = assemble_fit(model, ["Fc", "Fv", "F0"][:p], est[:, :p], se[:, :p], confidence,
                    int(used.sum(0).min()) - p, rms, vrange, used.sum(0))
    # the level of the samples in the windows used (the window sums weight them equally)
    in_used = np.zeros((len(t), nv), bool)
    for j in range(nv):
        for a, b in zip(starts[used[:, j]], stops[used[:, j]], strict=True):
            in_used[a:b + 1, j] = True
    fit.set_level(log.v, in_used, covs)
    fit.settings = {"method": "momentum", "window": window, "offset": offset, "v_min": v_min,
                    "confidence": confidence, "torque_hold": torque_hold, "hac_lags": hac_lags,
                    "velocity_scale": vs, "velocity_scale_source": str(velocity_scale),
                    "robot": robot.name}
    return fit
