"""The cylindrical-pair estimator on one sample, in plain Python floats (paper 000, docs/pair.md).

This is the one implementation of :class:`~.estimator.PairEstimator`: :meth:`~.PairEstimator.update`
checks one sample and calls :func:`estimate_sample`; :meth:`~.PairEstimator.estimate` checks a
whole log and runs :func:`estimate_sample` over its samples. Readings in sensor axes (N, N m),
angles in rad, accelerations in world axes (m/s^2).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from forceobs.errors import InvalidParameter
from forceobs.sensors.pair.dynamic import moments_spatial, resultant
from forceobs.sensors.pair.model import signed_geometry
from forceobs.sensors.pair.static import (
    contact_forces,
    line_of_action,
    sense_moments,
    split_two_point,
)

if TYPE_CHECKING:
    from forceobs.sensors.pair.bands import PairBands
    from forceobs.sensors.pair.estimator import PairEstimator

_NAN = float("nan")


def _floats(name: str, value: ArrayLike, n: int) -> list[float]:
    """``value`` as ``n`` finite Python floats (fast path for lists and numpy rows)."""
    seq = value.tolist() if isinstance(value, (np.ndarray, np.generic)) else value
    if (not isinstance(seq, Sequence) or isinstance(seq, (str, bytes)) or len(seq) != n
            or any(isinstance(x, (list, tuple)) for x in seq)):
        raise InvalidParameter(name, np.shape(value), f"give {n} numbers for one sample")
    out = [float(x) for x in seq]
    if not all(math.isfinite(x) for x in out):
        raise InvalidParameter(name, out, f"{name} must be finite")
    return out


def _scalar(name: str, value: ArrayLike) -> float:
    if isinstance(value, (int, float, np.integer, np.floating)):
        v = float(value)
    else:
        if np.size(value) != 1:
            raise InvalidParameter(name, np.shape(value), "give one number for one sample")
        v = float(np.asarray(value, float).reshape(-1)[0])
    if not math.isfinite(v):
        raise InvalidParameter(name, v, f"{name} must be finite")
    return v


def _rotation(value: ArrayLike) -> list[list[float]]:
    """A (3, 3) rotation as nested floats, checked like :func:`.model.check_rotations`."""
    R = value if isinstance(value, np.ndarray) else np.asarray(value, float)
    if R.shape == (1, 3, 3):
        R = R[0]
    r = R.tolist() if R.shape == (3, 3) else None
    if r is None or not all(math.isfinite(x) for row in r for x in row):
        raise InvalidParameter("sensor_rotation", R.shape, "give one finite rotation (3, 3)")
    err = 0.0
    for i in range(3):
        for j in range(3):
            dot = r[0][i] * r[0][j] + r[1][i] * r[1][j] + r[2][i] * r[2][j]
            err = max(err, abs(dot - (1.0 if i == j else 0.0)))
    det = (r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
           - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
           + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]))
    if err > 1e-6 or det < 0:
        raise InvalidParameter("sensor_rotation[0]", np.round(R, 6).tolist(),
                               "is not a rotation (R^T R = I, det R = +1); pass the sensor's "
                               "world rotation, e.g. from robot.dynamics.frame_placement_batch")
    return r


class StreamState:
    """What :meth:`PairEstimator.update` keeps between samples: the moving-average buffer, the
    held friction direction and cached lever arms."""

    def __init__(self) -> None:
        self.buffer: list[list[float]] = []
        self.last_motion = 1.0
        self.moved = False
        self.levers: dict[tuple[float, float, float], tuple[list[float], ...]] = {}

    def reset(self) -> None:
        self.buffer.clear()
        self.last_motion = 1.0
        self.moved = False


def _levers(est: PairEstimator, st: StreamState, beta: float, motion: float
            ) -> tuple[list[float], ...]:
    """``M2, M3`` per unit ``f_a`` / ``f_b`` for both senses, from :func:`.moments_spatial`."""
    key = (beta, motion, est.spin)
    if key not in st.levers:
        geo = signed_geometry(est.geometry, motion)
        pa, ma = moments_spatial(1.0, 0.0, geo, beta=beta, spin=est.spin * motion)
        pb, mb = moments_spatial(0.0, 1.0, geo, beta=beta, spin=est.spin * motion)
        st.levers[key] = (pa[0, 1:].tolist(), pb[0, 1:].tolist(), ma[0, 1:].tolist(),
                          mb[0, 1:].tolist())
    return st.levers[key]


def update_sample(est: PairEstimator, st: StreamState, reading: ArrayLike, *,
                  platform_acc: ArrayLike | None, ee_z_acc: ArrayLike,
                  sensor_rotation: ArrayLike | None, motion: ArrayLike | None,
                  ee_z_vel: ArrayLike | None, alpha: ArrayLike | None, beta: ArrayLike | None
                  ) -> dict[str, Any]:
    """Check one sample's inputs and estimate it (:func:`estimate_sample`)."""
    raw = _floats("reading", reading, 6)
    al = est.alpha if alpha is None else _scalar("alpha", alpha)
    be = est.beta if beta is None else _scalar("beta", beta)
    ze = _scalar("ee_z_acc", ee_z_acc)
    acc = [0.0, 0.0, 0.0] if platform_acc is None else _floats("platform_acc", platform_acc, 3)
    r = None if sensor_rotation is None else _rotation(sensor_rotation)
    v = None if ee_z_vel is None else _scalar("ee_z_vel", ee_z_vel)
    mot = 1.0 if motion is None else _scalar("motion", motion)
    if v is None and mot not in (1.0, -1.0):
        raise InvalidParameter("motion", mot, "give +1 (sleeve moving up) or -1 (down) per "
                               "sample, or the axial velocity ee_z_vel")
    return estimate_sample(est, st, raw, al, be, ze, acc, r, v, mot)


def state_from_d(F_R: float, M_R: float, d: float, b: PairBands) -> str:
    """Contact type from the resultant (N, N m) and the d_value (m), sec. 3: the first match of
    null (eq. 13-14, no division), two-point (a couple without a net force, or d beyond the
    guards), line, single-point, else ambiguous."""
    f_in = b.a1 <= F_R <= b.a2
    dd = d if math.isfinite(d) else math.inf
    if f_in and b.b1 <= M_R <= b.b2:
        return "null"
    if f_in or dd < b.d1 - b.guard or dd > b.d4 + b.guard:
        return "two_point"
    if b.d2 < dd < b.d3:
        return "line"
    if b.d1 <= dd <= b.d2 or b.d3 <= dd <= b.d4:
        return "single"
    return "ambiguous"


def state_from_forces(f_a: float, f_b: float, min_force: float) -> str:
    """Force-based contact type alone (sec. 2.2): ``single`` stands for single or line."""
    on_a, on_b = f_a > min_force, f_b > min_force
    return "two_point" if on_a and on_b else ("single" if on_a or on_b else "null")


def action_of(state: str, F_R: float, f_a: float, f_b: float, d: float, sense: int
              ) -> tuple[str, float, float]:
    """Table 1: action, translation (N along ``n``), rotation (N m about ``m``). Two-point contact
    without a sense, ambiguous and saturated samples: a translation along the resultant."""
    if state == "null":
        return "none", 0.0, 0.0
    if state in ("single", "line"):
        return "translate", F_R, 0.0
    if state == "two_point" and sense != 0:
        sign = (F_R > 0) - (F_R < 0)
        lever = abs(d) if math.isfinite(d) else 0.0
        return ("translate_rotate", sign * min(max(f_a, 0.0), max(f_b, 0.0)),
                -sense * abs(f_a - f_b) * lever)
    return "translate_resultant", F_R, 0.0


def estimate_sample(est: PairEstimator, st: StreamState, raw: list[float], al: float, be: float,
                    ze: float, acc: list[float], r: list[list[float]] | None, v: float | None,
                    motion: float) -> dict[str, Any]:
    """One checked sample: the reading (6 floats, sensor axes), ``alpha``, ``beta`` (rad), ``Z_e''``
    and the platform acceleration (world axes, m/s^2), the sensor's world rotation (nested floats
    or None), the axial velocity (m/s or None) and the friction direction (+1/-1) to use when
    there is no velocity or it has not moved yet. Returns :meth:`PairEstimate.sample`'s dict."""
    geo, b = est.geometry, est.bands
    # friction direction: the velocity's sign; below min_speed the last direction holds
    moving = True
    mot = motion
    if v is not None:
        moving = abs(v) >= est.min_speed
        if moving:
            mot = math.copysign(1.0, v)
            st.moved = True
        elif st.moved:
            mot = st.last_motion
    st.last_motion = mot
    sat = False
    if est.ranges is not None:
        lim = est.saturation
        sat = any(abs(x) >= lim * rg for x, rg in zip(raw, est.ranges.tolist(), strict=True))
    m, g, lg = geo.m, geo.g, geo.l_g
    w = raw
    sin_t, cos_t = 0.0, 1.0
    if r is not None:
        # model.level_readings: remove the weight seen at R, add it back along -F1
        fw = [-m * g * r[2][0], -m * g * r[2][1], -m * g * r[2][2]]      # R^T (0, 0, -m g)
        # moment of the weight at -l_g F1 about the origin, sensor axes: (-l_g, 0, 0) x fw
        mw = [0.0, lg * fw[2], -lg * fw[1]]
        w = [raw[0] - fw[0] - m * g, raw[1] - fw[1], raw[2] - fw[2],
             raw[3] - mw[0], raw[4] - mw[1], raw[5] - mw[2]]
        # tilt of the sleeve axis F1 towards the contact-plane lateral n (rotation about m)
        sin_t = r[0][0] * math.cos(al) + r[1][0] * math.sin(al)
        cos_t = r[2][0]
    # causal moving average over est.window readings
    buf = st.buffer
    buf.append(w)
    if len(buf) > est.window:
        del buf[0]
    if len(buf) > 1:
        k = len(buf)
        w = [sum(x[i] for x in buf) / k for i in range(6)]
    F1, F2, F3, _, M2, M3 = w
    mu = mot * geo.mu
    th = math.atan2(sin_t, cos_t)
    s, c = math.sin(th), math.cos(th)
    lt, lw, Rr = geo.l_t, geo.l_w, geo.R
    if est.environment == "static":
        F_R, M_R = F2, M3                                                   # eq. (9)-(10)
        load = m * (g + ze)
        f_a_eq, f_b_eq = contact_forces(F2, F1, s, c, mu, 0.0, load)       # eq. (1)-(2)
        plus, minus = sense_moments(f_a_eq, f_b_eq, lt, lw, mu * Rr)        # eq. (5)-(6)
        ep, em = (M3 - plus) ** 2, (M3 - minus) ** 2
        sep = abs(plus - minus)
    else:
        cb, sb = math.cos(be), math.sin(be)
        a_lat = acc[0] * math.cos(al) + acc[1] * math.sin(al)
        F_R, M_R = resultant(F2, F3, M2, M3, cb, sb, m * a_lat, lg)         # eq. (35)-(36)
        load = m * (g + acc[2] + ze)
        f_a_eq, f_b_eq = contact_forces(F2 * cb - F3 * sb, F1, s, c, mu, m * a_lat,
                                        load)                               # eq. (15)-(16)
        la_p, lb_p, la_m, lb_m = _levers(est, st, be, mot)                  # eq. (19), (23)
        inertial = m * a_lat * lg
        meas = (M2 - inertial * sb, M3 - inertial * cb)
        plus2 = [f_a_eq * la_p[i] + f_b_eq * lb_p[i] for i in range(2)]
        minus2 = [f_a_eq * la_m[i] + f_b_eq * lb_m[i] for i in range(2)]
        ep = sum((meas[i] - plus2[i]) ** 2 for i in range(2))
        em = sum((meas[i] - minus2[i]) ** 2 for i in range(2))
        sep = math.hypot(plus2[0] - minus2[0], plus2[1] - minus2[1])
    ident = sep > est.min_separation                                        # eq. (8), (33)
    sense = (1 if ep <= em else -1) if ident else 0                         # eq. (7), (27)-(30)
    d = line_of_action(F_R, M_R, mot * geo.mu * Rr) if abs(F_R) > 1e-9 else _NAN  # (12), (34)
    state = state_from_d(F_R, M_R, d, b)
    force_state = state_from_forces(f_a_eq, f_b_eq, b.min_force)
    # a two-point contact near eq. 14's ratio puts F_R and M_R inside the null bands, but the
    # friction it makes (F1) does not vanish: the force-based approach sees it
    if state == "null" and force_state == "two_point" and sense != 0:
        state = "two_point"
    # contact forces without mu (ours, static.forces_mu_free): the force along n in world axes is
    # f_b - f_a; for two-point contact the moment about m gives the second equation
    lateral = F_R * cos_t + (F1 + load) * sin_t
    if state == "null":
        f_a = f_b = 0.0
    elif state == "two_point" and sense != 0:
        d_a, d_b = (lt, lt + lw) if sense > 0 else (lt + lw, lt)
        f_a, f_b = split_two_point(lateral, M_R, d_a, d_b, sin_t, cos_t, mu, Rr)
        f_a, f_b = max(f_a, 0.0), max(f_b, 0.0)
    else:
        f_a, f_b = max(-lateral, 0.0), max(lateral, 0.0)
    if sat:
        state = "saturated"
    action, translation, rotation = action_of(state, F_R, f_a, f_b, d, sense)
    return {"state": state, "d_value": d, "F_R": F_R, "M_R": M_R, "f_a": f_a, "f_b": f_b,
            "sense": sense, "identifiable": ident, "force_state": force_state, "action": action,
            "translation": translation, "rotation": rotation, "f_a_eq": f_a_eq,
            "f_b_eq": f_b_eq, "theta": th, "motion": mot, "moving": moving, "saturated": sat}
