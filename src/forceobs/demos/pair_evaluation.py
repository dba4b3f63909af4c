"""Accuracy of the pair estimator on forward-model data, and the paper's sensitivity figures.

:func:`state_grid` builds a grid of contact states, senses, forces and misalignments;
:func:`grid_accuracy` scores the d_value and the force-based classification on it for several
true friction coefficients (the estimator keeps the nominal one), the comparison of sec. 4.
:func:`friction_sensitivity` and :func:`small_angle_deviation` give the curves of fig. 6-7 and 3.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from forceobs.sensors.pair.bands import PairBands
from forceobs.sensors.pair.estimator import PairEstimator
from forceobs.sensors.pair.model import STATES, PairGeometry, ft_reading, layout, sensor_rotation
from forceobs.sensors.pair.static import d_value_planar, forces_planar


def state_grid(geometry: PairGeometry | None = None, *,
               forces: tuple[float, ...] = (10.0, 20.0, 50.0, 100.0),
               tilts: tuple[float, ...] = (0.25, 0.5, 1.0),
               ratios: tuple[float, ...] = (0.25, 0.5, 1.0, 2.0, 4.0),
               line_positions: tuple[float, ...] = (0.2, 0.35, 0.5, 0.65, 0.8)
               ) -> dict[str, np.ndarray]:
    """Grid of contact cases for the forward model.

    Single-point and two-point cases are tilted by ``tilt * theta_max`` in their sense; line
    contact is aligned (``theta = 0``); null contact is tilted too.

    Returns:
        Arrays (M,): ``state``, ``sense``, ``theta`` (rad), ``f_a``, ``f_b`` (N), ``d_a``, ``d_b``
        (m).
    """
    geo = geometry or PairGeometry()
    rows: list[tuple[str, int, float, float, float, int, float]] = []
    for sense, tilt in itertools.product((1, -1), tilts):
        rows.append(("null", sense, tilt, 0.0, 1.0, -1, 0.5))
        for f, side in itertools.product(forces, (-1, 1)):
            rows.append(("single", sense, tilt, f, 1.0, side, 0.5))
        for f, k in itertools.product(forces, ratios):
            rows.append(("two_point", sense, tilt, f / max(k, 1.0), k, -1, 0.5))
    for sense, f, side, lp in itertools.product((1, -1), forces, (-1, 1), line_positions):
        rows.append(("line", sense, 0.0, f, 1.0, side, lp))
    st, se, ti, fo, ra, si, lpos = (np.array(c) for c in zip(*rows, strict=True))
    lay = layout(st, se, fo, ratio=ra, side=si, line_position=lpos, geometry=geo)
    return {"state": st, "sense": se, "theta": se * ti * geo.theta_max, **lay}


def grid_accuracy(geometry: PairGeometry | None = None, *,
                  true_mu: tuple[float, ...] = (0.145, 0.10, 0.12, 0.17, 0.20),
                  bands: PairBands | None = None, environment: str = "static",
                  alpha: float = 0.0, beta: float = 0.0, level: bool = True
                  ) -> list[dict[str, Any]]:
    """Classification scores on :func:`state_grid` for each true friction coefficient.

    Returns:
        One row per ``true_mu``: ``mu``, ``n``, ``d_value`` (fraction of states right),
        ``force_based`` (fraction right, line counted as single since it cannot tell them apart),
        ``sense`` (fraction right over two-point cases with ``f_a != -f_b``), ``per_state``
        (d_value accuracy per state), ``force_error_eq`` and ``force_error_split``: the largest
        error (N) of ``f_a, f_b`` over the contact cases, by the paper's eq. 1-4 at the nominal
        mu and by the mu-free split. ``level``: pass the sensor rotation (weight removal).
    """
    geo = geometry or PairGeometry()
    grid = state_grid(geo)
    est = PairEstimator(geo, bands, environment=environment, alpha=alpha, beta=beta, spin=0.0)
    rows = []
    for mu in true_mu:
        w = ft_reading(geo, grid["f_a"], grid["f_b"], grid["d_a"], grid["d_b"],
                       theta=grid["theta"], alpha=alpha, beta=beta, mu=mu)
        rot = sensor_rotation(grid["theta"], alpha, beta) if level else None
        out = est.estimate(w, sensor_rotation=rot)
        truth = grid["state"]
        coarse = np.where(truth == "line", "single", truth)
        two = truth == "two_point"
        touch = truth != "null"
        rows.append({
            "mu": mu, "n": len(truth),
            "d_value": float(np.mean(out.state == truth)),
            "force_based": float(np.mean(out.force_state == coarse)),
            "sense": float(np.mean(out.sense[two] == grid["sense"][two])),
            "per_state": {s: float(np.mean(out.state[truth == s] == s)) for s in STATES},
            "force_error_eq": float(max(np.abs(out.f_a_eq - grid["f_a"])[touch].max(),
                                        np.abs(out.f_b_eq - grid["f_b"])[touch].max())),
            "force_error_split": float(max(np.abs(out.f_a - grid["f_a"])[touch].max(),
                                           np.abs(out.f_b - grid["f_b"])[touch].max())),
        })
    return rows


def friction_sensitivity(geometry: PairGeometry | None = None, *, f_a: float = 100.0,
                         assumed_mu: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Single-point contact at A (near edge) with the true ``geometry.mu``, estimated with a
    wrong (``assumed_mu``) friction coefficient: fig. 6-7 / sec. 4 of paper 000.

    Returns:
        ``mu`` (K,) assumed, ``f_a_error`` (K,) in N (eq. 3 estimate - true), ``d_value`` (K,) m.
    """
    geo = geometry or PairGeometry()
    mus = np.linspace(0.1, 0.2, 11) if assumed_mu is None else np.asarray(assumed_mu, float)
    w = ft_reading(geo, f_a, 0.0, geo.l_t, geo.l_t + geo.l_w, theta=0.0)
    err, d = np.empty(len(mus)), np.empty(len(mus))
    for i, mu in enumerate(mus):
        wrong = geo.replace(mu=float(mu))
        err[i] = forces_planar(w, wrong)[0][0] - f_a
        d[i] = d_value_planar(w, wrong)[0]
    return {"mu": mus, "f_a_error": err, "d_value": d}


def small_angle_deviation(geometry: PairGeometry | None = None, *, theta: float | None = None,
                          forces: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Error of eq. (3)-(4) against the exact eq. (1)-(2) at misalignment ``theta`` (fig. 3).

    Two-point contact with ``f_a, f_b`` over ``forces`` x ``forces`` (default 0-100 N).

    Returns:
        ``f_a``, ``f_b`` (K,) true forces; ``da``, ``db`` (K,) errors of eq. (3), (4) in N.
    """
    geo = geometry or PairGeometry()
    th = geo.theta_max if theta is None else float(theta)
    fs = np.linspace(0, 100, 11) if forces is None else np.asarray(forces, float)
    A, B = (x.ravel() for x in np.meshgrid(fs, fs))
    w = ft_reading(geo, A, B, geo.l_t, geo.l_t + geo.l_w, theta=th)
    ea, eb = forces_planar(w, geo)
    return {"f_a": A, "f_b": B, "da": ea - A, "db": eb - B}
