"""Contact point on a spherical shell from a wrench (paper 003, eq. 11-16).

The wrench ``[f; m]`` (N, N m) applied to the plate, world or plate axes, moment about the shell
centre, is one force at ``R = r [cos b cos a, cos b sin a, sin b]`` (alpha ``a``, beta ``b``).
:func:`estimate_shell_contact_normal`: eq. (16), a normal force;
:func:`estimate_shell_contact`: ``r`` known, Gauss-Newton on ``m = R x f``;
:func:`estimate_shell_contact_free`: ``r`` free, CasADi over several wrenches.
Well-posedness, pulls and the paper's slips: docs/stewart.md.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from forceobs.errors import ConvergenceError, InvalidParameter
from forceobs.model.spatial import line_of_action, skew


@dataclass(frozen=True)
class ShellContact:
    """A contact point on (or near) the shell.

    Attributes:
        alpha, beta: Azimuth (``atan2(y, x)``, world axes at the shell centre) and elevation above
            the x-y plane, rad.
        radius: Distance from the shell centre, m; ``point``: (3,), m, from the shell centre.
        residual: ``|R x f - m|`` (N m) left over (largest over the wrenches used).
        iterations: Solver iterations (0 for the direct formula).
        well_posed: False when the equations are ill-conditioned, the residual is above the
            tolerance (the line of action misses the shell), or the force pulls.
        condition: Smallest over largest singular value of the moment equations (1 best, 0
            undetermined); ``nan`` where not used.
        pull: The force points out of the body (the point is where it would leave it); a
            :class:`PullWarning` is issued.
    """

    alpha: float
    beta: float
    radius: float
    point: np.ndarray
    residual: float
    iterations: int = 0
    well_posed: bool = True
    condition: float = float("nan")
    pull: bool = False

    @property
    def alpha_deg(self) -> float:
        """Azimuth in degrees."""
        return float(np.degrees(self.alpha))

    @property
    def beta_deg(self) -> float:
        """Elevation in degrees."""
        return float(np.degrees(self.beta))


class PullWarning(UserWarning):
    """The wrench's force points out of the shell: a pull, not a push."""


def _warn_pull(where: str) -> None:
    warnings.warn(f"{where}: the force points out of the shell (a pull, not a push); the point "
                  "returned is not a contact point, check the sign of the wrench", PullWarning,
                  stacklevel=3)


def shell_point(alpha: float, beta: float, radius: float) -> np.ndarray:
    """``R = r [cos b cos a, cos b sin a, sin b]`` (m), the contact point of eq. (12)."""
    cb = np.cos(beta)
    return radius * np.array([cb * np.cos(alpha), cb * np.sin(alpha), np.sin(beta)])


def _split(wrench: np.ndarray, min_force: float) -> tuple[np.ndarray, np.ndarray]:
    w = np.asarray(wrench, float)
    if w.shape != (6,) or not np.all(np.isfinite(w)):
        shown = np.round(w, 6).tolist() if w.size <= 6 else f"shape {w.shape}"
        raise InvalidParameter("wrench", shown,
                               "must be 6 finite numbers [fx, fy, fz, mx, my, mz] (N, N m)")
    f, m = w[:3], w[3:]
    if not np.linalg.norm(f) > min_force:
        raise InvalidParameter("wrench", np.round(w, 6).tolist(),
                               f"force {np.linalg.norm(f):.3g} N is not above min_force="
                               f"{min_force:g} N: nobody pushes, there is no contact point")
    return f, m


def _angles(p: np.ndarray) -> tuple[float, float]:
    return float(np.arctan2(p[1], p[0])), float(np.arctan2(p[2], np.hypot(p[0], p[1])))


def estimate_shell_contact_normal(wrench: np.ndarray, radius: float, *, min_force: float = 0.5
                                  ) -> ShellContact:
    """Contact point for a force normal to the shell, eq. (16), from the force alone.

    ``wrench`` (6,) at the shell centre, world axes; ``radius`` m (only places the point); forces
    not above ``min_force`` N have none.

    Raises:
        InvalidParameter: The force is (close to) zero.
    """
    f, m = _split(wrench, min_force)
    n = -f / np.linalg.norm(f)
    a, b = _angles(n)
    p = radius * n
    return ShellContact(a, b, float(radius), p, float(np.linalg.norm(np.cross(p, f) - m)))


def _moment_jacobian(alpha: float, beta: float, radius: float, f: np.ndarray) -> np.ndarray:
    """``J_e = d(R x f)/d(alpha, beta)``, shape (3, 2) (eq. (14), subscripts fixed)."""
    ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
    dR_da = radius * np.array([-cb * sa, cb * ca, 0.0])
    dR_db = radius * np.array([-sb * ca, -sb * sa, cb])
    return np.column_stack([np.cross(dR_da, f), np.cross(dR_db, f)])


def _gauss_newton(alpha: float, beta: float, radius: float, f: np.ndarray, m: np.ndarray,
                  tol: float, max_iter: int) -> tuple[float, float, float, int]:
    res = np.inf
    for it in range(max_iter + 1):
        e = np.cross(shell_point(alpha, beta, radius), f) - m      # eq. (13), moments minus data
        res = float(np.linalg.norm(e))
        Je = _moment_jacobian(alpha, beta, radius, f)
        step = np.linalg.pinv(Je) @ e                              # J_e^* = (Je^T Je)^-1 Je^T
        if np.linalg.norm(step) < tol or it == max_iter:
            return alpha, beta, res, it
        alpha, beta = alpha - step[0], beta - step[1]
    return alpha, beta, res, max_iter


def estimate_shell_contact(wrench: np.ndarray, radius: float, *,
                           guess: tuple[float, float] | None = None, min_force: float = 0.5,
                           tol: float = 1e-12, max_iter: int = 50, max_residual: float = 0.02,
                           min_beta: float | None = None) -> ShellContact:
    """Contact point on a shell of fixed radius from force and moment, eq. (12)-(14).

    Gauss-Newton on ``R(a, b) x f - m``, from ``guess`` or from both points where the line of action
    meets the shell (or its closest point), keeping the one where the force enters (``R . f < 0``).

    Args:
        wrench: Applied wrench at the shell centre, world axes (N, N m), (6,).
        radius: Shell radius, m; ``guess``: one start ``(alpha, beta)``, rad.
        min_force: Forces not above this (N) have no contact point.
        tol: Step size (rad) that ends the iteration.
        max_residual: ``well_posed`` False when the moment left exceeds this fraction of ``|f| r``.
        min_beta: Lowest elevation of the shell's surface, rad (0 for a dome on the plate): rules
            out an entry below it, so a pull is recognised; without it a pull reads as a push on
            the opposite side (the wrenches are the same).

    Raises:
        InvalidParameter: Zero force or a non-positive radius.
        ConvergenceError: Gauss-Newton did not settle.

    Warns:
        PullWarning: The force points out of the shell at every solution (``pull`` True).
    """
    if not radius > 0:
        raise InvalidParameter("radius", radius, "must be a positive shell radius in m")
    f, m = _split(wrench, min_force)
    p0, u, _ = line_of_action(np.r_[f, m], min_force=0.0)   # line point closest to the centre
    d = np.sqrt(max(radius ** 2 - p0 @ p0, 0.0))
    starts = [_angles(p0 - d * u), _angles(p0 + d * u)] if guess is None else [guess]
    best: tuple | None = None
    for a0, b0 in starts:
        a, b, res, it = _gauss_newton(a0, b0, radius, f, m, tol, max_iter)
        if it >= max_iter:
            continue
        p = shell_point(a, b, radius)
        if min_beta is not None and b < min_beta - 1e-9:
            continue                        # not on the shell's surface
        # prefer entry points (force into the shell), then the smaller residual
        key = (bool(p @ f > 1e-6 * radius * np.linalg.norm(f)), res)
        if best is None or key < best[0]:
            best = (key, a, b, p, res, it)
    if best is None:
        raise ConvergenceError("shell contact point (Gauss-Newton)", float("nan"), max_iter,
                               "give a guess=(alpha, beta) near the point or check the wrench"
                               + ("" if min_beta is None else " and min_beta"))
    (pull, _), a, b, p, res, it = best
    a = float(np.arctan2(np.sin(a), np.cos(a)))
    Je = _moment_jacobian(a, b, radius, f)
    s = np.linalg.svd(Je, compute_uv=False)
    if pull:
        _warn_pull("estimate_shell_contact")
    ok = res <= max_residual * np.linalg.norm(f) * radius and not pull
    return ShellContact(a, float(b), float(radius), p, res, it, bool(ok),
                        float(s[-1] / s[0]) if s[0] > 0 else 0.0, bool(pull))


def estimate_shell_contact_free(wrenches: np.ndarray, *,
                                radius_bounds: tuple[float, float] = (0.0, 1.0),
                                min_force: float = 0.5, min_condition: float = 0.05,
                                min_radius: float = 1e-3, max_residual: float = 0.02,
                                min_beta: float | None = None) -> ShellContact:
    """Contact point with the radius free: constrained least squares over wrenches (CasADi).

    ``min_p sum_k |p x f_k - m_k|^2`` with ``r_lo <= |p| <= r_hi`` and ``p . f_k <= 0`` (IPOPT).
    Parallel forces (one wrench) leave the line of action: not ``well_posed``, the point the one of
    the line closest to the centre within the bounds.

    Args:
        wrenches: (K, 6) or (6,) at the shell centre, world axes, all from one contact point.
        radius_bounds: Allowed distance of the point from the centre, m.
        min_force: Wrenches whose force is not above this (N) are rejected.
        min_condition: Smallest over largest singular value below which the point is ill-posed.
        min_radius: Closer to the centre than this (m): no defined angles, ill-posed.
        max_residual: Ill-posed when the largest moment left exceeds this fraction of ``|f_k| |p|``.

    Raises:
        InvalidParameter: A zero force, or bounds that are not ``0 <= lo < hi``.

    Warns:
        PullWarning: The unconstrained point has ``p . f_k > 0`` for a wrench (``pull`` True).
    """
    import casadi as ca

    W = np.atleast_2d(np.asarray(wrenches, float))
    if W.ndim != 2 or W.shape[1] != 6:
        raise InvalidParameter("wrenches", W.shape, "must have shape (K, 6)")
    lo, hi = (float(v) for v in radius_bounds)
    if not 0 <= lo < hi:
        raise InvalidParameter("radius_bounds", radius_bounds, "need 0 <= lo < hi (m)")
    fs, ms = zip(*(_split(w, min_force) for w in W), strict=True)
    F, Mo = np.array(fs), np.array(ms)
    A = -skew(F).reshape(-1, 3)                     # p x f = -[f]x p, stacked per wrench
    b = Mo.ravel()
    scale = float(np.max(np.linalg.norm(F, axis=1)))
    sv = np.linalg.svd(A / scale, compute_uv=False)
    condition = float(sv[-1] / sv[0])
    p = ca.SX.sym("p", 3)
    r2 = ca.dot(p, p)
    # tiny pull towards the centre picks the closest point of the line when the data leave a line
    obj = ca.sumsqr((ca.DM(A) @ p - ca.DM(b)) / scale) + 1e-10 * r2 / max(hi, 1e-9) ** 2
    g = ca.vertcat(r2, ca.DM(F / scale) @ p)
    nlp = {"x": p, "f": obj, "g": g}
    opts: dict[str, str | int | float] = {"ipopt.print_level": 0, "print_time": 0,
                                          "ipopt.sb": "yes", "ipopt.tol": 1e-14,
                                          "ipopt.acceptable_tol": 1e-12}
    solver = ca.nlpsol("contact_free", "ipopt", nlp, opts)
    x0, *_ = np.linalg.lstsq(A, b, rcond=None)
    x0_free = x0.copy()
    n0 = np.linalg.norm(x0)
    if not lo <= n0 <= hi:
        x0 = x0 / n0 * 0.5 * (lo + hi) if n0 > 0 else np.array([0.0, 0.0, 0.5 * (lo + hi)])
    sol = solver(x0=x0, lbg=[lo ** 2] + [-np.inf] * len(F), ubg=[hi ** 2] + [0.0] * len(F))
    pt = np.asarray(sol["x"], float).ravel()
    res_k = np.linalg.norm(np.cross(pt, F) - Mo, axis=1)
    res = float(np.max(res_k))
    r = float(np.linalg.norm(pt))
    a, bb = _angles(pt) if r > 0 else (float("nan"), float("nan"))
    # a pull: the point the data alone give (no sign constraint) has the force leaving the body
    pull = bool(condition >= min_condition and np.any(F @ x0_free > 1e-9 * np.linalg.norm(
        F, axis=1) * max(np.linalg.norm(x0_free), 1e-300)))
    if pull:
        _warn_pull("estimate_shell_contact_free")
    fit = bool(np.all(res_k <= max_residual * np.linalg.norm(F, axis=1) * max(r, min_radius)))
    ok = condition >= min_condition and r >= min_radius and fit and not pull
    return ShellContact(a, bb, r, pt, res, int(solver.stats().get("iter_count", 0)), bool(ok),
                        condition, pull)
