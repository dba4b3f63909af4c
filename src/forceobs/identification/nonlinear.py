"""Nonlinear friction shapes (tanh, Stribeck, Gaz sigmoid) fitted by least squares with CasADi.

Per joint, with ``y = tau - (M qdd + C qd + g)`` from :mod:`.friction_id`, minimise
``sum_k (tau_f(qd_k; theta) - y_k)^2`` over the shape parameters ``theta`` with bounds (IPOPT
through ``casadi.nlpsol``). The start comes from the linear Coulomb-viscous fit. Standard errors
use the Gauss-Newton Jacobian at the optimum in the same Newey-West sandwich as the linear fit.
Only these models need CasADi; the Coulomb-viscous identifier does not import it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, TypedDict

import numpy as np

from forceobs.errors import ConvergenceError, InvalidParameter
from forceobs.friction.law import FrictionModel, coulomb_viscous_columns
from forceobs.friction.models import GazSigmoid, StribeckFriction, TanhFriction, bounded_lstsq
from forceobs.identification.fit import FrictionFit, assemble_fit, excited_velocity_range
from forceobs.identification.lsq_stats import hac_covariance

if TYPE_CHECKING:
    import casadi

    from forceobs.model.robot import Robot

#: Largest number of samples per joint handed to IPOPT (the rest is thinned out evenly).
MAX_POINTS = 1500

class Shape(TypedDict):
    """One friction shape's parameter names and their lower and upper bounds."""

    params: tuple[str, ...]
    lb: tuple[float, ...]
    ub: tuple[float, ...]


#: Parameter names, lower and upper bounds of each shape (the start comes from the linear fit).
SHAPES: dict[str, Shape] = {
    "tanh": {"params": ("Fc", "Fv", "vs", "F0"), "lb": (0.0, 0.0, 1e-4, -np.inf),
             "ub": (np.inf, np.inf, 1.0, np.inf)},
    "stribeck": {"params": ("Fc", "Fs", "vs", "Fv", "F0"), "lb": (0.0, 0.0, 1e-3, 0.0, -np.inf),
                 "ub": (np.inf, np.inf, 2.0, np.inf, np.inf)},
    "gaz": {"params": ("phi1", "phi2", "phi3"), "lb": (0.0, 0.1, -0.5),
            "ub": (np.inf, 200.0, 0.5)},
}


def _expression(model: str, x: casadi.SX, v: casadi.SX) -> casadi.SX:
    """The shape of ``model`` on symbols: the friction class's own law, evaluated by CasADi."""
    from forceobs.friction.models import CASADI_MATH, SHAPE_MODELS

    params = [x[i] for i in range(len(SHAPES[model]["params"]))]
    return SHAPE_MODELS[model].law(v, *params, xp=CASADI_MATH)


def _start(model: str, v: np.ndarray, y: np.ndarray) -> np.ndarray:
    Fc, Fv, F0 = bounded_lstsq(coulomb_viscous_columns(v), y, 2)
    if model == "tanh":
        return np.array([Fc, Fv, 0.02, F0])
    if model == "stribeck":
        return np.array([Fc, 1.2 * Fc, 0.1, Fv, F0])
    # Gaz: saturation at about phi1/2 each way; include what viscous growth the data shows
    span = np.percentile(y, 99) - np.percentile(y, 1)
    return np.array([max(span, 1e-3), 10.0, 0.0])


def fit_shape(model: str, v: np.ndarray, y: np.ndarray, *, offset: bool = True,
              max_iter: int = 300) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fit one joint's friction shape (``tanh``, ``stribeck`` or ``gaz``) with IPOPT.

    Args:
        v, y: Velocities in rad/s and friction torques in N m, (n,).
        offset: Fit ``F0`` (``tanh``/``stribeck``); otherwise it is held at zero.

    Returns:
        The parameters (p,), the residual (n,), and the Jacobian of the model (n, p).

    Raises:
        ConvergenceError: IPOPT failed.
    """
    import casadi as cs

    shape = SHAPES[model]
    p = len(shape["params"])
    lb, ub = np.array(shape["lb"], float), np.array(shape["ub"], float)
    if not offset and "F0" in shape["params"]:
        k = shape["params"].index("F0")
        lb[k] = ub[k] = 0.0
    if model == "stribeck" and len(v):
        # a Stribeck velocity below the slowest sample is not seen by the data: any Fs fits
        # there (a rise of 1e5 N m within 1 mrad/s was the fit of a real log); keep it >= that
        k = shape["params"].index("vs")
        lb[k] = min(max(lb[k], float(np.abs(v).min())), ub[k])
    x0 = np.clip(_start(model, v, y), lb, ub)
    scale = max(float(np.std(y)), 1e-6)
    xs_ = cs.SX.sym("x", p)
    vs_ = cs.SX.sym("v")
    point = cs.Function("point", [xs_, vs_], [_expression(model, xs_, vs_)])
    x = cs.MX.sym("x", p)
    pred = point.map(len(v))(x, cs.DM(v).T).T  # (n, 1), one graph node per shape, not per sample
    res = (pred - cs.DM(y)) / scale
    f = 0.5 * cs.sumsqr(res) / len(v)
    solver = cs.nlpsol("fit", "ipopt", {"x": x, "f": f},
                       {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False,
                        "ipopt.max_iter": max_iter, "ipopt.tol": 1e-12})
    sol = solver(x0=x0, lbx=lb, ubx=ub)
    status = solver.stats()["return_status"]
    xs = np.asarray(sol["x"]).ravel()
    if status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level") or not np.isfinite(xs).all():
        raise ConvergenceError(f"{model} friction fit", float(np.sqrt(2 * float(sol["f"]))),
                               int(solver.stats()["iter_count"]),
                               f"IPOPT says {status}; try --model coulomb-viscous or more data")
    J = cs.Function("J", [x], [cs.jacobian(pred, x)])
    P = cs.Function("P", [x], [pred])
    jac = np.asarray(J(xs))
    r = np.asarray(P(xs)).ravel() - y
    return xs, r, jac


def fit_nonlinear(robot: Robot, model: str, v: np.ndarray, y: np.ndarray, mask: np.ndarray, *,
                  offset: bool, confidence: float, lags: int) -> FrictionFit:
    """Per-joint nonlinear friction fit on prepared data; see :func:`identify_friction`.

    The samples are thinned evenly to at most :data:`MAX_POINTS` per joint (the smoothing window
    already correlates neighbours, so little information is lost) and the HAC lags with them.
    """

    if model not in SHAPES:
        raise InvalidParameter("model", model, f"use one of {', '.join(SHAPES)}")
    shape = SHAPES[model]
    names = list(shape["params"])
    if model != "gaz" and not offset:
        names.remove("F0")
    keep = [shape["params"].index(n) for n in names]
    nv = robot.nv
    est = np.zeros((nv, len(shape["params"])))
    se = np.zeros_like(est)
    rms = np.zeros(nv)
    # densely sampled, smoothed logs are oversampled: thin to about MAX_POINTS per joint
    samples = mask.sum(0)
    stride = max(1, int(np.ceil(samples.max() / MAX_POINTS)))
    v, y, mask = v[::stride], y[::stride], mask[::stride]
    lags = max(1, int(np.ceil(lags / stride)))
    for j in range(nv):
        m = mask[:, j]
        xs, r, jac = fit_shape(model, v[m, j], y[m, j], offset=offset)
        A = np.zeros((len(m), jac.shape[1]))
        e = np.zeros(len(m))
        A[m], e[m] = jac, r
        free = [i for i in range(jac.shape[1]) if i in keep]
        cov = hac_covariance([(A[:, free], e)], lags) * m.sum() / max(m.sum() - len(free), 1)
        est[j] = xs
        se[j, free] = np.sqrt(np.clip(np.diag(cov), 0, None))
        rms[j] = float(np.sqrt(np.mean(r ** 2)))
    fm = make_model(model, robot.dof_names, est)
    return assemble_fit(fm, names, est[:, keep], se[:, keep], confidence,
                     int(mask.sum(0).min()) - len(names), rms, excited_velocity_range(v, mask),
                     samples)


def make_model(model: str, names: list[str], est: np.ndarray) -> FrictionModel:
    """The friction model of shape ``model`` from a parameter table (nv, p) in SHAPES order."""
    cols = {n: est[:, i] for i, n in enumerate(SHAPES[model]["params"])}
    if model == "tanh":
        return TanhFriction(names, cols["Fc"], cols["Fv"], cols["vs"], cols["F0"])
    if model == "stribeck":
        return StribeckFriction(names, cols["Fc"], cols["Fs"], cols["vs"], cols["Fv"], cols["F0"])
    return GazSigmoid(names, cols["phi1"], cols["phi2"], cols["phi3"])


def fit_shape_with_base(robot: Robot, model: str, v: np.ndarray, tau: np.ndarray,
                        Yb: np.ndarray, mask: np.ndarray, start: FrictionModel, *,
                        offset: bool, beta_lb: np.ndarray | None = None
                        ) -> tuple[FrictionModel, np.ndarray]:
    """Nonlinear shape and rigid-body base parameters together, by variable projection.

    ``min_theta |(I - Q Q^T)(tau - tau_f(theta))|^2`` (``Q`` an orthonormal basis of the base
    regressor) by SciPy's bounded trust-region least squares, then ``beta`` by linear LS.

    Args:
        v, tau, Yb: Velocities (n, nv), torques (n, nv), base regressor (n, nv, nb).
        mask: Usable samples (n, nv).
        start: A model of the same shape to start from (e.g. the fit with beta held).
        beta_lb: Lower bounds of ``beta`` (nb,), e.g. the rotor inertias' (``-inf``: none).

    Returns:
        The friction model and ``beta`` (nb,).
    """
    from scipy.linalg import qr
    from scipy.optimize import least_squares

    shape = SHAPES[model]
    names = shape["params"]
    nv = robot.nv
    p = len(names)
    lb = np.tile(np.array(shape["lb"], float), (nv, 1))
    ub = np.tile(np.array(shape["ub"], float), (nv, 1))
    x0 = np.column_stack([getattr(start, n) for n in names]).astype(float)
    fixed = np.zeros((nv, p), bool)
    if not offset and "F0" in names:
        fixed[:, names.index("F0")] = True
    free = ~fixed.ravel()
    x0 = np.clip(x0, lb + 1e-12 * np.isfinite(lb), ub - 1e-12 * np.isfinite(ub))
    A = Yb[mask]
    Q, _ = qr(A, mode="economic")
    b = tau[mask]
    scale = max(float(np.std(b)), 1e-9)

    def full(z: np.ndarray) -> np.ndarray:
        x = x0.ravel().copy()
        x[free] = z
        return x.reshape(nv, p)

    def residual(z: np.ndarray) -> np.ndarray:
        e = b - make_model(model, list(robot.dof_names), full(z)).torque(v)[mask]
        return (e - Q @ (Q.T @ e)) / scale

    sol = least_squares(residual, x0.ravel()[free], bounds=(lb.ravel()[free], ub.ravel()[free]),
                        method="trf", x_scale="jac", max_nfev=200)
    fm = make_model(model, list(robot.dof_names), full(sol.x))
    if beta_lb is None or not np.isfinite(beta_lb).any():
        beta = np.linalg.lstsq(A, b - fm.torque(v)[mask], rcond=None)[0]
    else:
        from scipy.optimize import lsq_linear

        beta = lsq_linear(A, b - fm.torque(v)[mask], bounds=(beta_lb, np.inf), method="bvls").x
    return fm, beta
