"""Joint friction (and optionally base inertial parameters) from a contact-free log.

Without contact ``y = tau - (M qdd + C qd + g) = tau_f(qd) = Fc s(qd) + Fv qd + F0`` (N m,
thesis 001 eq. 3.4): per joint a bounded least squares (``Fc, Fv >= 0``) on the samples where
the joint slides (above ``v_min``, away from reversals). ``with_inertia`` fits the base
parameters too (:mod:`.regressor`). Intervals: ``blocks`` (model error, the default) or ``hac``
(noise only). The rules, their reasons and the figures: docs/friction.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from forceobs.checks import per_joint
from forceobs.errors import InvalidParameter, LogError
from forceobs.friction.law import CoulombViscous, coulomb_viscous_columns
from forceobs.friction.models import bounded_lstsq
from forceobs.identification.differentiate import Differentiator, clock_summary
from forceobs.identification.fit import (
    FrictionFit,
    InertiaFit,
    assemble_fit,
    excited_velocity_range,
)
from forceobs.identification.lsq_stats import (
    bounded_fit,
    jackknife_block_covariance,
    long_run_scores,
    t_quantile,
)
from forceobs.identification.regressor import (
    BaseColumns,
    base_columns,
    condition_number,
    inertial_parameters,
    parameter_names,
    regressor_batch,
    structural_base_columns,
)

if TYPE_CHECKING:
    from forceobs.io.log import JointLog
    from forceobs.model.robot import Robot

MODELS = ("coulomb-viscous", "tanh", "stribeck", "gaz")
MIN_SAMPLES = 30
INTERVALS = ("blocks", "hac")
#: Contiguous blocks of the run the ``blocks`` intervals take the model error from.
BLOCKS = 8
#: A joint slower than this many standard deviations of its velocity noise may be stuck.
STUCK_SIGMAS = 3.0
#: Samples of the local cubic fit of the velocity noise estimate (:func:`stuck_speed`).
NOISE_WINDOW = 11


@dataclass
class Prepared:
    """Signals of a log ready for regression (smoothed, differentiated, trimmed)."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    tau: np.ndarray
    mask: np.ndarray  # (N, nv) samples usable per joint
    dt: float  # median sample interval, s
    window: int
    clock: dict = field(default_factory=dict)  # even or not, median/min/max step


def stuck_speed(log: JointLog) -> np.ndarray:
    """Per joint, the speed in rad/s below which a joint of ``log`` may be stuck:
    :data:`STUCK_SIGMAS` x the white noise of its logged velocity.

    The noise is the residual of a local cubic fit over :data:`NOISE_WINDOW` samples, its
    scale taken robustly (1.4826 x the median absolute residual, over the samples whose logged
    velocity is not exactly 0) and divided by ``sqrt(1 - S_ii)`` (the fit's leverage): the few
    places where the velocity is not locally cubic (reversals, where friction switches, and
    stops) do not count as noise, samples resting at an exact 0 do not make it vanish.
    """
    from scipy.signal import savgol_coeffs, savgol_filter

    v = np.asarray(log.v, float)
    if len(v) < 3 * NOISE_WINDOW or not np.isfinite(v).all():
        return np.zeros(v.shape[1])       # prepare() says what is wrong with the log
    leverage = float(savgol_coeffs(NOISE_WINDOW, 3)[NOISE_WINDOW // 2])
    h = NOISE_WINDOW // 2
    e = (v - savgol_filter(v, NOISE_WINDOW, 3, axis=0, mode="interp"))[h:-h]
    moving = v[h:-h] != 0
    sigma = np.array([1.4826 * np.median(np.abs(e[moving[:, k], k])) if moving[:, k].any()
                      else 0.0 for k in range(v.shape[1])])
    return STUCK_SIGMAS * sigma / np.sqrt(1.0 - leverage)


def prepare(robot: Robot, log: JointLog, *, v_min: float | np.ndarray,
            differentiator: Differentiator,
            reversal_guard: bool = True, torque_hold: str = "zoh") -> Prepared:
    """Validate a contact-free log and return smoothed signals and the per-joint sample mask.

    Raises:
        LogError: Too short, NaN, or too few moving samples.
    """
    log.validate(robot)
    n = len(log.t)
    if n < MIN_SAMPLES:
        raise LogError(f"only {n} samples; friction identification needs at least "
                       f"{MIN_SAMPLES} (a few seconds of motion)", column="t")
    clock = clock_summary(log.t)
    dt = clock["median_dt"]
    # an uneven clock: the filters fit their polynomials in time (differentiate.py)
    ck = dt if clock["even"] else log.t
    w = differentiator.samples(dt) if differentiator.method == "savgol" else 3
    if n < 3 * w:
        raise LogError(f"{n} samples is too short for the {w}-sample differentiator window; "
                       "record a longer log or pass a shorter window", column="t")
    if torque_hold not in ("zoh", "linear"):
        raise InvalidParameter("torque_hold", torque_hold, "use zoh or linear")
    vs = differentiator.smooth(log.v, ck)
    tau = differentiator.smooth(log.tau, ck)
    qs = differentiator.smooth(log.q, ck) if robot.nq == robot.nv else log.q.copy()
    t = log.t
    if torque_hold == "zoh":
        # tau_k acts over [t_k, t_k+1): regress at the interval midpoints, where the difference
        # of the smoothed velocity is the mean acceleration the held torque produced
        h = np.diff(t)[:, None]
        a = np.diff(vs, axis=0) / h
        v = 0.5 * (vs[1:] + vs[:-1])
        q = 0.5 * (qs[1:] + qs[:-1]) if robot.nq == robot.nv else qs[:-1]
        tau, t, raw_v = tau[:-1], t[:-1] + 0.5 * h[:, 0], 0.5 * (log.v[1:] + log.v[:-1])
        n -= 1
    else:
        a = differentiator.derivative(log.v, ck)
        v, q, raw_v = vs, qs, log.v
    v_min = np.broadcast_to(np.asarray(v_min, float), (robot.nv,))
    mask = np.abs(v) > v_min
    half = w // 2 + 1
    mask[:half] = False
    mask[n - half:] = False
    if reversal_guard:
        s = np.sign(raw_v)
        for j in range(robot.nv):
            flips = np.flatnonzero(s[1:, j] != s[:-1, j])
            if flips.size:
                lo = np.clip(flips - half + 1, 0, n)
                hi = np.clip(flips + half + 1, 0, n)
                d = np.zeros(n + 1, int)
                np.add.at(d, lo, 1)
                np.add.at(d, hi, -1)
                near = np.cumsum(d[:n]) > 0
                mask[:, j] &= ~near
    if log.contact is not None:
        mask &= ~log.contact[:n, None]
    if not (np.abs(log.v) > v_min).any():
        raise LogError(f"the robot never moves faster than v_min={_speeds(v_min)} rad/s; "
                       "friction needs "
                       "motion (record an excitation run: forceobs excite)", column="v")
    return Prepared(t, q, v, a, tau, mask, dt, w, clock)


def _speeds(v_min: np.ndarray) -> str:
    v = np.asarray(v_min, float)
    return f"{v.flat[0]:g}" if np.all(v == v.flat[0]) else ", ".join(f"{x:.3g}" for x in v)


def _check_coverage(robot: Robot, prep: Prepared, offset: bool) -> None:
    names = robot.dof_names
    few = [names[j] for j in range(robot.nv) if prep.mask[:, j].sum() < MIN_SAMPLES]
    if few:
        raise LogError(f"joints {few} have fewer than {MIN_SAMPLES} usable samples above v_min; "
                       "move them (forceobs excite) or lower --v-min", column="v")
    if offset:
        one_way = [names[j] for j in range(robot.nv)
                   if min((prep.v[prep.mask[:, j], j] > 0).sum(),
                          (prep.v[prep.mask[:, j], j] < 0).sum()) < MIN_SAMPLES // 3]
        if one_way:
            raise LogError(f"joints {one_way} move in one direction only, so Coulomb friction and "
                           "offset cannot be told apart; move both ways or pass offset=False "
                           "(--no-offset)", column="v")


def identify_friction(robot: Robot, log: JointLog, *, model: str = "coulomb-viscous",
                      offset: bool = True, with_inertia: bool = False,
                      v_min: float | np.ndarray | None = None,
                      differentiator: Differentiator | None = None, confidence: float = 0.95,
                      hac_lags: int | None = None, decimate: int | None = None,
                      torque_hold: str = "zoh", velocity_scale: float | str = "robot",
                      intervals: str = "blocks", blocks: int = BLOCKS) -> FrictionFit:
    """Identify joint friction (and optionally base inertial parameters) from a contact-free log.

    Args:
        log: Contact-free ``t, q, v, tau``, the clock may be uneven; samples flagged in
            ``log.contact`` are left out.
        model: ``coulomb-viscous`` (linear), or ``tanh``, ``stribeck``, ``gaz`` (CasADi,
            :mod:`.nonlinear`).
        offset: Fit a constant torque offset ``F0`` per joint.
        with_inertia: Identify the rigid-body base parameters too (else the URDF's are used).
        v_min: Samples slower than this (rad/s, scalar or per joint) are left out; default for
            ``coulomb-viscous`` and ``stribeck`` :func:`stuck_speed`, 0.0 for ``tanh``/``gaz``.
        differentiator: How ``qdd`` is obtained (default Savitzky-Golay, 50 ms, order 3).
        hac_lags: Newey-West lags, samples (default: twice the window).
        decimate: Use every n-th sample (default: 1, or about 2000 per joint with inertia).
        torque_hold: ``zoh`` (``tau[k]`` held over ``[t_k, t_k+1)``: regression at the interval
            midpoints) or ``linear`` (instantaneous samples).
        velocity_scale: ``tanh(qd / vs)`` smoothing of ``coulomb-viscous``: ``"robot"`` (the preset,
            else 0, the exact sign), ``"fit"`` (one scale for all joints) or a number in rad/s; the
            fitted model keeps the shape the regression used.
        intervals: ``blocks`` (model error included) or ``hac`` (noise only; forced for the
            nonlinear shapes and ``with_inertia``); ``blocks``: number of blocks (>= 3).

    Raises:
        InvalidParameter: Unknown model or bad option.
        LogError: The log is too short, contains NaN, or does not move the joints enough.
    """
    if model not in MODELS:
        raise InvalidParameter("model", model, f"use one of {', '.join(MODELS)}")
    if not 0 < confidence < 1:
        raise InvalidParameter("confidence", confidence, "must be in (0, 1), e.g. 0.95")
    if intervals not in INTERVALS:
        raise InvalidParameter("intervals", intervals, f"use one of {', '.join(INTERVALS)}")
    if not (isinstance(blocks, (int, np.integer)) and blocks >= 3):
        raise InvalidParameter("blocks", blocks, "give an integer >= 3 (8 by default)")
    shape = scale_spec(robot, velocity_scale, model)
    smooth_model = model in ("tanh", "gaz")
    v_min_rule = "given"
    if v_min is None:
        v_min_rule = "none" if smooth_model else f"{STUCK_SIGMAS:g} x velocity noise"
        v_min = 0.0 if smooth_model else stuck_speed(log)
        if not smooth_model and shape != "fit" and float(shape) > 0:
            v_min = np.maximum(v_min, 2.0 * float(shape))
            v_min_rule += f", at least 2 x the sign smoothing {float(shape):g} rad/s"
    one = np.size(v_min) == 1
    vm = per_joint("v_min", np.ravel(v_min)[0] if one else v_min, robot.nv, bound=">= 0",
                   hint=f"give a speed >= 0 rad/s, or {robot.nv} of them (one per joint)")
    v_min = float(vm[0]) if one else vm
    diff = differentiator or Differentiator()
    prep = prepare(robot, log, v_min=v_min, differentiator=diff,
                   reversal_guard=not smooth_model, torque_hold=torque_hold)
    _check_coverage(robot, prep, offset and model != "gaz")
    n = len(prep.t)
    if decimate is None:
        decimate = max(1, n // 2000) if with_inertia else 1
    if decimate < 1:
        raise InvalidParameter("decimate", decimate, "must be a positive integer")
    sel = np.arange(0, n, decimate)
    lags = hac_lags if hac_lags is not None else max(1, (2 * prep.window) // decimate)
    settings = {"model": model, "offset": offset, "with_inertia": with_inertia,
                "v_min": v_min if np.ndim(v_min) == 0 else [float(x) for x in np.ravel(v_min)],
                "v_min_rule": v_min_rule,
                "differentiator": {"method": diff.method, "window": diff.window,
                                   "order": diff.order},
                "confidence": confidence, "hac_lags": lags, "decimate": decimate,
                "torque_hold": torque_hold, "clock": prep.clock,
                "robot": robot.name,
                "intervals": intervals if model == "coulomb-viscous" and not with_inertia
                else "hac"}
    if settings["intervals"] == "blocks":
        settings["blocks"] = int(blocks)
    if model == "coulomb-viscous":
        settings["velocity_scale"] = shape
        settings["velocity_scale_source"] = velocity_scale if isinstance(velocity_scale, str) \
            else "given"

    inertia = None
    mask = prep.mask[sel]
    v = prep.v[sel]
    if shape == "fit":
        # the shape lives at low speed and at the reversals: search it on every sample, then
        # fit Fc, Fv (, F0) with it on the usual samples (away from reversals, above v_min)
        low = prepare(robot, log, v_min=0.0, differentiator=diff, reversal_guard=False,
                      torque_hold=torque_hold)
        vs = fit_velocity_scale(robot, low, sel, offset)
        if settings["v_min_rule"] != "given":
            # the default's floor of twice the sign smoothing, now that it is known
            v_min = np.maximum(v_min, 2.0 * vs)
            settings["v_min"] = [float(x) for x in v_min]
            settings["v_min_rule"] = (f"{settings['v_min_rule']}, at least 2 x the fitted sign "
                                      f"smoothing {vs:.4g} rad/s")
            prep.mask &= np.abs(prep.v) > v_min
            _check_coverage(robot, prep, offset)
            mask = prep.mask[sel]
    else:
        vs = 0.0 if model != "coulomb-viscous" else float(shape)
    if with_inertia:
        y, inertia, inertia_friction_se, Yb = _fit_rigid_body(robot, prep, sel, offset, lags, vs)
        assert inertia.index is not None and inertia.nominal is not None
        beta_lb = armature_bounds(robot, inertia.index, inertia.nominal)
    else:
        rb = robot.dynamics.rnea_batch(prep.q[sel], prep.v[sel], prep.a[sel])
        y = prep.tau[sel] - rb
    if model == "coulomb-viscous":
        settings["velocity_scale_value"] = vs
        block = None
        if settings["intervals"] == "blocks":
            block = block_index(prep.t[sel], mask, int(blocks))
        fit = _fit_linear(robot, v, y, mask, offset, confidence, lags, vs, block,
                          int(blocks))
    else:
        from forceobs.identification.nonlinear import fit_nonlinear

        fit = fit_nonlinear(robot, model, v, y, mask, offset=offset, confidence=confidence,
                            lags=lags)
        if inertia is not None:
            # the Coulomb-viscous start leaves the shape's misfit in beta: solve shape and beta
            # together (variable projection), then report the shape's errors given beta
            from forceobs.identification.nonlinear import fit_shape_with_base

            tau = prep.tau[sel]
            fm, beta = fit_shape_with_base(robot, model, v, tau, Yb, mask, fit.model,
                                           offset=offset, beta_lb=beta_lb)
            y = tau - np.einsum("nja,a->nj", Yb, beta)
            fit = fit_nonlinear(robot, model, v, y, mask, offset=offset, confidence=confidence,
                                lags=lags)
            inertia.values = beta
    if inertia is not None and model == "coulomb-viscous":
        # friction errors from the joint fit, which include the base parameters' uncertainty
        se = inertia_friction_se.reshape(robot.nv, -1)
        k = t_quantile(confidence, int(mask.sum(0).min()) - se.shape[1])
        for i, name in enumerate(fit.params):
            fit.stderr[name] = se[:, i].copy()
            fit.ci_low[name] = fit.params[name] - k * se[:, i]
            fit.ci_high[name] = fit.params[name] + k * se[:, i]
    if fit.level is None:
        fit.set_level(v, mask)
    fit.inertia = inertia
    fit.settings = settings
    return fit


def scale_spec(robot: Robot, velocity_scale: float | str, model: str) -> float | str:
    """``"fit"`` or the sign smoothing in rad/s the ``coulomb-viscous`` fit uses."""
    if velocity_scale == "fit":
        if model != "coulomb-viscous":
            raise InvalidParameter("velocity_scale", velocity_scale,
                                   f"is fitted only for coulomb-viscous; {model} has its own "
                                   "shape parameters")
        return "fit"
    if velocity_scale == "robot":
        return float(getattr(robot.friction, "velocity_scale", 0.0) or 0.0) \
            if isinstance(robot.friction, CoulombViscous) else 0.0
    try:
        vs = float(velocity_scale)
    except (TypeError, ValueError):
        vs = float("nan")
    if not (np.isfinite(vs) and vs >= 0):
        raise InvalidParameter("velocity_scale", velocity_scale,
                               "use 'robot', 'fit' or a number >= 0 in rad/s (0 = exact sign)")
    return vs


#: Search range of a fitted sign smoothing, rad/s.
SCALE_RANGE = (1e-4, 0.5)


def fit_velocity_scale(robot: Robot, prep: Prepared, sel: np.ndarray, offset: bool) -> float:
    """One sign smoothing ``vs`` shared by all joints: minimises the summed, per-joint
    normalised residual of the linear fit (a bounded 1-D search over ``log vs``).

    Only samples with ``|qd| < 20 vs`` tell the shapes apart, so the log must move slowly
    through its reversals for the fit to mean anything; the exact sign (``vs`` at the lower end)
    is what a log without such samples gives.
    """
    from scipy.optimize import minimize_scalar

    rb = robot.dynamics.rnea_batch(prep.q[sel], prep.v[sel], prep.a[sel])
    y = prep.tau[sel] - rb
    v, mask = prep.v[sel], prep.mask[sel]
    scale = np.array([max(float(np.std(y[mask[:, j], j])), 1e-12) for j in range(robot.nv)])

    def cost(log_vs: float) -> float:
        vs = float(np.exp(log_vs))
        total = 0.0
        for j in range(robot.nv):
            m = mask[:, j]
            A = coulomb_viscous_columns(v[m, j], vs, offset)
            x = bounded_lstsq(A, y[m, j], 2)
            total += float(np.mean((y[m, j] - A @ x) ** 2)) / scale[j] ** 2
        return total

    lo, hi = np.log(SCALE_RANGE[0]), np.log(SCALE_RANGE[1])
    grid = np.linspace(lo, hi, 15)
    costs = [cost(g) for g in grid]
    i = int(np.argmin(costs))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    if a == b:
        return float(np.exp(grid[i]))
    res = minimize_scalar(cost, bounds=(a, b), method="bounded", options={"xatol": 1e-3})
    return float(np.exp(res.x if res.fun <= costs[i] else grid[i]))


def block_index(t: np.ndarray, mask: np.ndarray, blocks: int) -> np.ndarray:
    """Block of each sample (N,): ``blocks`` contiguous blocks of equal duration over the span
    where some joint is used (``mask`` (N, nv))."""
    used = np.flatnonzero(mask.any(axis=1))
    t0, t1 = t[used[0]], t[used[-1]]
    width = max((t1 - t0) / blocks, np.finfo(float).tiny)
    return np.clip(((t - t0) // width).astype(int), 0, blocks - 1)


def _fit_linear(robot: Robot, v: np.ndarray, y: np.ndarray, mask: np.ndarray, offset: bool,
                confidence: float, lags: int, velocity_scale: float = 0.0,
                block: np.ndarray | None = None, blocks: int = BLOCKS) -> FrictionFit:
    """Per-joint bounded LS of ``y_j = Fc s(v_j) + Fv v_j (+ F0)`` (``s = sign`` or
    ``tanh(v / velocity_scale)``); errors from the time blocks ``block`` (N,) of the run and
    ``blocks`` velocity bins (module docstring), or HAC without them."""
    nv = robot.nv
    p = 3 if offset else 2
    est = np.zeros((nv, 3))
    se = np.zeros((nv, 3))
    rms = np.zeros(nv)
    covs = []
    dofs: list[int] = []
    for j in range(nv):
        m = mask[:, j]
        A = np.where(m[:, None], coulomb_viscous_columns(v[:, j], velocity_scale, offset), 0.0)
        x, e, cov = bounded_fit(A, y[:, j], m, lags=lags if block is None else None)
        if cov is None:
            assert block is not None
            edges = np.quantile(v[m, j], np.linspace(0.0, 1.0, blocks + 1)[1:-1])
            cov_t, used_t = jackknife_block_covariance(A, e, block)
            cov_v, used_v = jackknife_block_covariance(A, e, np.searchsorted(edges, v[:, j]))
            cov = cov_t + cov_v
            dofs.append(min(used_t, used_v) - 1)
        covs.append(cov)
        est[j, :p] = x
        se[j, :p] = np.sqrt(np.clip(np.diag(cov), 0, None))
        rms[j] = float(np.sqrt(np.mean(e[m] ** 2)))
    names = ["Fc", "Fv", "F0"][:p]
    model = CoulombViscous(robot.dof_names, est[:, 0], est[:, 1], est[:, 2],
                           velocity_scale=velocity_scale)
    dof = min(dofs) if dofs else int(mask.sum(0).min()) - p
    spread = np.sqrt(2.0) if dofs else 1.0
    fit = assemble_fit(model, names, est, se, confidence, dof, rms,
                    excited_velocity_range(v, mask), mask.sum(0), spread)
    fit.dof = dof
    fit.set_level(v, mask, covs)
    return fit


def _fit_rigid_body(robot: Robot, prep: Prepared, sel: np.ndarray, offset: bool, lags: int,
                    velocity_scale: float = 0.0
                    ) -> tuple[np.ndarray, InertiaFit, np.ndarray, np.ndarray]:
    """Joint LS of base parameters and Coulomb-viscous friction.

    Bounded: ``Fc, Fv >= 0`` and every rotor inertia the written parameters carry (see
    :meth:`InertiaFit.full_parameters`) ``>= 0`` (:func:`armature_bounds`).

    Returns ``tau - Y beta`` (n, nv), the base parameters, the friction standard errors and the
    base regressor (n, nv, n_base).
    """
    nv = robot.nv
    Yfull = regressor_batch(robot, prep.q[sel], prep.v[sel], prep.a[sel])  # (n, nv, P)
    mask = prep.mask[sel]
    rows = Yfull[mask]  # (rows, P), only usable samples
    base = prefer_link_columns(robot, base_columns(robot, rows), rows)
    structural = structural_base_columns(robot)
    Yb = Yfull[:, :, base.index]  # (n, nv, nb)
    nb = base.rank
    # the starting model's base parameters on this data (dependent columns folded in)
    Ybm = rows[:, base.index]
    nominal = np.linalg.lstsq(Ybm, rows @ inertial_parameters(robot), rcond=None)[0]
    beta_lb = armature_bounds(robot, base.index, nominal)
    pf = 3 if offset else 2
    F = coulomb_viscous_columns(prep.v[sel], velocity_scale, offset)
    A = np.concatenate([Yb, F], axis=2)  # (n, nv, nb + nv pf)
    b = prep.tau[sel]
    # weight each joint by its residual level (first pass unweighted)
    Am, bm = A[mask], b[mask]
    lb = np.full(A.shape[2], -np.inf)
    lb[:nb] = beta_lb
    for j in range(nv):
        lb[nb + j * pf: nb + j * pf + 2] = 0.0
    from scipy.optimize import lsq_linear

    x = lsq_linear(Am, bm, bounds=(lb, np.inf), method="trf").x
    e = np.where(mask, b - A @ x, 0.0)
    sigma = np.array([np.sqrt(np.mean(e[mask[:, j], j] ** 2)) + 1e-12 for j in range(nv)])
    Aw, bw = A / sigma[None, :, None], b / sigma
    x = lsq_linear(Aw[mask], bw[mask], bounds=(lb, np.inf), method="trf").x
    ew = np.where(mask, bw - Aw @ x, 0.0)
    Awm = np.where(mask[:, :, None], Aw, 0.0)
    inv = np.linalg.pinv(np.einsum("nja,njb->ab", Awm, Awm))
    scores = np.einsum("nja,nj->na", Awm, ew)  # joints share beta: sum their scores per sample
    cov = inv @ long_run_scores(scores, lags) @ inv
    se = np.sqrt(np.clip(np.diag(cov), 0, None))
    cond = condition_number(Am)
    inertia = InertiaFit(base.names, x[:nb].copy(), se[:nb].copy(), base.rank, structural.rank,
                         base.n_params, cond, base.index.copy(), nominal)
    y = b - np.einsum("nja,a->nj", Yb, x[:nb])
    return y, inertia, se[nb:].copy(), Yb


def prefer_link_columns(robot: Robot, base: BaseColumns, rows: np.ndarray) -> BaseColumns:
    """Swap each base column that is a rotor inertia for a link parameter whose column is the
    same (parallel: the first joint's ``Izz`` and its armature), so that what the data cannot
    tell apart is written on the link (which :mod:`.physical` can keep physical) and the rotor
    inertia keeps its starting value."""
    first = 10 * (robot.model.njoints - 1)
    norms = np.linalg.norm(rows, axis=0)
    index = list(base.index)
    for k, i in enumerate(base.index):
        if i < first or norms[i] == 0:
            continue
        u = rows[:, i] / norms[i]
        for c in range(first):
            if c in index or norms[c] == 0:
                continue
            if abs(float(u @ rows[:, c]) / norms[c]) > 1 - 1e-10:
                index[k] = c
                break
    if index == list(base.index):
        return base
    order = np.argsort(index)
    names = parameter_names(robot)
    new = np.asarray(index)[order]
    return BaseColumns(new, base.rank, base.n_params, [names[i] for i in new])


def armature_bounds(robot: Robot, index: np.ndarray, nominal: np.ndarray) -> np.ndarray:
    """Lower bounds of the base parameters that keep every rotor inertia ``>= 0`` (kg m^2).

    A base column that is a DoF's armature is written as ``armature + (beta - nominal)``
    (:meth:`InertiaFit.full_parameters`), so ``beta >= nominal - armature``; other columns are
    unbounded (``-inf``).
    """
    lb = np.full(len(index), -np.inf)
    first = 10 * (robot.model.njoints - 1)
    arm = np.asarray(robot.model.armature, float)
    for k, i in enumerate(index):
        if i >= first:
            lb[k] = nominal[k] - arm[i - first]
    return lb
