"""Hybrid contact-state estimator of a cylindrical pair (paper 000, sec. 4-6, Table 1).

The d_value approach decides the contact type (robust to friction errors, sec. 4); for two-point
contact the force-based approach adds the contact forces and the sense of the misalignment.
Controller actions follow Table 1: none / translational / translational + rotational, with the
translational correction from the smaller of ``f_a, f_b`` and the rotational one from
``|f_a - f_b| d`` (sec. 6); ambiguous states get a translational correction along the resultant.

Sign conventions of the outputs (contact plane, see :mod:`.model`): ``translation`` is a
force in N along the contact-plane lateral ``n`` (move the tool along it to relieve the contact);
``rotation`` is a moment in N m about the contact-plane normal ``m`` (turn the tool about it; it
always opposes the identified misalignment).

Example::

    est = PairEstimator(environment="static")
    out = est.estimate(readings)             # whole log, (N, 6) -> PairEstimate
    for w in readings: s = est.update(w)     # streaming, same numbers sample by sample
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from forceobs.errors import InvalidParameter
from forceobs.sensors.pair.bands import PairBands
from forceobs.sensors.pair.dynamic import forces_spatial, resultant_spatial, sense_moments_spatial
from forceobs.sensors.pair.model import (
    AMBIGUOUS,
    STATES,
    PairGeometry,
    broadcast_acceleration,
    check_rotations,
    contact_frame,
    level_readings,
    signed_geometry,
)
from forceobs.sensors.pair.static import (
    as_readings,
    broadcast_series,
    d_value,
    forces_mu_free,
    forces_planar,
    moments_planar,
    sense_from_moments,
)
from forceobs.sensors.pair.stream import StreamState, update_sample

ENVIRONMENTS = ("static", "dynamic")
#: State of a sample whose reading reached the sensor's range (its numbers are clipped).
SATURATED = "saturated"
_LABELS = np.array((*STATES, AMBIGUOUS))
ACTIONS = ("none", "translate", "translate_rotate", "translate_resultant")


@dataclass
class PairEstimate:
    """Per-sample output of the hybrid estimator (arrays of length N).

    Attributes:
        state: Contact type: ``null``, ``single``, ``line``, ``two_point`` or ``ambiguous``.
        d_value: Line of action of the resultant below the sensor origin, m (NaN when undefined).
        F_R, M_R: Resultant contact force (N) and moment (N m) on the contact plane.
        f_a, f_b: Contact forces at A and B, N, split from the resultant without the friction
            coefficient (ours: ``F_R`` for single and line contact, ``F_R``, ``M_R`` and the
            sense for two-point contact; :func:`.static.forces_mu_free`).
        sense: Misalignment sense from the moments, +1/-1, 0 when not identifiable.
        identifiable: False where the computed moments coincide (``f_a = -f_b``, eq. 8, 33).
        force_state: Contact type of the force-based approach alone (``single`` = single or line).
        action: ``none``, ``translate``, ``translate_rotate`` or ``translate_resultant``.
        translation: Translational correction, N along the contact-plane lateral ``n``.
        rotation: Rotational correction, N m about the contact-plane normal ``m``.
        f_a_eq, f_b_eq: The paper's force-based contact forces, N (eq. 1-4 or 15-18, with the
            tilt from the sensor rotation when given); they need the friction coefficient.
        theta: Tilt of the sleeve used, rad (0 without a sensor rotation).
        motion: Friction direction used, +1 sleeve moving up, -1 down.
        moving: False where ``ee_z_vel`` was below ``min_speed`` (direction held).
        saturated: The reading reached the sensor's range (state ``saturated``).
        settings: Geometry, bands and options that produced the estimate.
    """

    state: np.ndarray
    d_value: np.ndarray
    F_R: np.ndarray
    M_R: np.ndarray
    f_a: np.ndarray
    f_b: np.ndarray
    sense: np.ndarray
    identifiable: np.ndarray
    force_state: np.ndarray
    action: np.ndarray
    translation: np.ndarray
    rotation: np.ndarray
    f_a_eq: np.ndarray
    f_b_eq: np.ndarray
    theta: np.ndarray
    motion: np.ndarray
    moving: np.ndarray
    saturated: np.ndarray
    settings: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.state)

    def sample(self, k: int) -> dict[str, Any]:
        """One sample as a dict of scalars."""
        names = ("state", "d_value", "F_R", "M_R", "f_a", "f_b", "sense", "identifiable",
                 "force_state", "action", "translation", "rotation", "f_a_eq", "f_b_eq",
                 "theta", "motion", "moving", "saturated")
        return {n: getattr(self, n)[k].item() for n in names}

    def arrays(self) -> dict[str, np.ndarray]:
        """The per-sample arrays by name (for ``numpy.savez``)."""
        return {k: v for k, v in self.__dict__.items() if isinstance(v, np.ndarray)}


def classify_d(F_R: np.ndarray, M_R: np.ndarray, d_value: np.ndarray, bands: PairBands
               ) -> np.ndarray:
    """Contact type from the resultant and the d_value (sec. 3; bands: :class:`PairBands`)."""
    F, M, d = (np.asarray(x, float) for x in (F_R, M_R, d_value))
    f_in = (F >= bands.a1) & (F <= bands.a2)
    m_in = (M >= bands.b1) & (M <= bands.b2)
    dd = np.where(np.isfinite(d), d, np.inf)
    # first match wins: null (eq. 13-14, no division), a couple without a net force (f_a = f_b,
    # d -> infinity) or d beyond the guards: two-point, line, single-point, else ambiguous
    two = f_in | (dd < bands.d1 - bands.guard) | (dd > bands.d4 + bands.guard)
    line = (dd > bands.d2) & (dd < bands.d3)
    single = ((dd >= bands.d1) & (dd <= bands.d2)) | ((dd >= bands.d3) & (dd <= bands.d4))
    code = np.where(f_in & m_in, 0, np.where(two, 3, np.where(line, 2, np.where(single, 1, 4))))
    return _LABELS[code]


def classify_forces(f_a: np.ndarray, f_b: np.ndarray, min_force: float) -> np.ndarray:
    """Force-based contact type alone (sec. 2.2): both small -> null, one -> single, both -> two."""
    a = np.asarray(f_a, float) > min_force
    b = np.asarray(f_b, float) > min_force
    return np.where(a & b, "two_point", np.where(a | b, "single", "null")).astype(str)


def controller_actions(state: np.ndarray, F_R: np.ndarray, f_a: np.ndarray, f_b: np.ndarray,
                       d_value: np.ndarray, sense: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Controller actions of Table 1 (paper 000).

    Returns:
        ``action`` (N,) names, ``translation`` (N,) in N along ``n``, ``rotation`` (N,) in N m
        about ``m``. Two-point contact without an identified sense is treated as ambiguous.
    """
    state = np.asarray(state, dtype=str)
    F, fa, fb, d = (np.asarray(x, float) for x in (F_R, f_a, f_b, d_value))
    sense = np.asarray(sense, int)
    null = state == "null"
    one = (state == "single") | (state == "line")
    two = (state == "two_point") & (sense != 0)
    action = np.where(null, "none", np.where(one, "translate", np.where(
        two, "translate_rotate", "translate_resultant")))
    # ambiguous and saturated samples: along the resultant (clipping keeps its sign)
    fmin = np.minimum(np.clip(fa, 0, None), np.clip(fb, 0, None))
    translation = np.where(null, 0.0, np.where(two, np.sign(F) * fmin, F))
    lever = np.where(np.isfinite(d), np.abs(d), 0.0)
    rotation = np.where(two, -sense * np.abs(fa - fb) * lever, 0.0)
    return action, translation, rotation


#: Full-scale ranges ``[F1, F2, F3, M1, M2, M3]`` (N, N m) of common sensors, ``F1`` being the
#: sensor's own z axis (along the sleeve). ATI Mini45 calibrations SI-580-20 and SI-290-10.
SENSOR_RANGES = {
    "mini45": (1160.0, 580.0, 580.0, 20.0, 20.0, 20.0),
    "mini45-si-290-10": (580.0, 290.0, 290.0, 10.0, 10.0, 10.0),
}


def _motion(motion: ArrayLike | None, velocity: ArrayLike | None, n: int, min_speed: float
            ) -> tuple[np.ndarray, np.ndarray]:
    """Signs of the sleeve's axial motion (N,) and whether it moves (N,).

    ``velocity`` (the sleeve's speed along the shaft relative to it, m/s, up positive) wins over
    ``motion``; below ``min_speed`` the last moving sign is held (friction keeps its direction
    until the motion reverses) and ``moving`` is False.
    """
    if velocity is None:
        m = broadcast_series("motion", 1.0 if motion is None else motion, n)
        if not np.isin(m, (-1.0, 1.0)).all():
            raise InvalidParameter("motion", float(m[~np.isin(m, (-1.0, 1.0))][0]),
                                   "give +1 (sleeve moving up) or -1 (down) per sample, or the "
                                   "axial velocity ee_z_vel")
        return m, np.ones(n, bool)
    v = broadcast_series("ee_z_vel", velocity, n)
    moving = np.abs(v) >= min_speed
    sign = np.where(moving, np.sign(v), 0.0)
    first = 1.0 if motion is None else float(np.atleast_1d(motion)[0])
    # hold the last non-zero sign (forward fill)
    idx = np.where(sign != 0, np.arange(n), -1)
    np.maximum.accumulate(idx, out=idx)
    held = np.where(idx >= 0, sign[np.maximum(idx, 0)], first)
    return held, moving


class PairEstimator:
    """Hybrid contact-state estimator, on whole logs (:meth:`estimate`) or streams (:meth:`update`).

    Args:
        geometry: The pair (default: the paper's rig).
        bands: Classifier tolerances (default :meth:`PairBands.default`).
        environment: ``static`` (planar, eq. 3-6 and 12) or ``dynamic`` (spatial, eq. 17-18,
            21-30, 34-36).
        alpha, beta: Contact-plane angle and sensor turn, rad (the planar case uses 0); per-sample
            values go to :meth:`estimate` / :meth:`update`.
        spin: Sign of the tool's axial rotation in the tangential friction (dynamic, eq. 20-26).
        window: Causal moving average over this many readings before estimating (1: raw data).
        min_separation: Sense identification margin ``|M(+) - M(-)|`` in N m.
        ranges: The sensor's full-scale ranges ``[F1, F2, F3, M1, M2, M3]`` (N, N m) or a name of
            :data:`SENSOR_RANGES`; readings at or beyond ``saturation`` of a range are flagged and
            get the state ``saturated`` (their numbers are clipped, not measured).
        saturation: Fraction of the range that counts as saturated (0.98).
        min_speed: With ``ee_z_vel``: slower than this (m/s) the friction direction is held.
    """

    def __init__(self, geometry: PairGeometry | None = None, bands: PairBands | None = None, *,
                 environment: str = "static", alpha: float = 0.0, beta: float = 0.0,
                 spin: float = 1.0, window: int = 1, min_separation: float = 0.05,
                 ranges: ArrayLike | None = None, saturation: float = 0.98,
                 min_speed: float = 1e-4) -> None:
        if environment not in ENVIRONMENTS:
            raise InvalidParameter("environment", environment,
                                   f"use one of {', '.join(ENVIRONMENTS)}")
        if int(window) != window or window < 1:
            raise InvalidParameter("window", window, "give a whole number of samples >= 1")
        for name, v in (("alpha", alpha), ("beta", beta), ("spin", spin),
                        ("min_separation", min_separation), ("min_speed", min_speed)):
            if np.ndim(v) != 0:
                raise InvalidParameter(name, np.shape(v), "give one number here; per-sample "
                                       "angles go to estimate(..., alpha=, beta=) or update()")
            if not np.isfinite(v):
                raise InvalidParameter(name, v, "must be a finite number")
        if not 0 < saturation <= 1:
            raise InvalidParameter("saturation", saturation, "give a fraction in (0, 1]")
        self.geometry = geometry or PairGeometry()
        self.bands = bands or PairBands.default(self.geometry)
        self.environment = environment
        self.alpha, self.beta, self.spin = float(alpha), float(beta), float(spin)
        self.window = int(window)
        self.min_separation = float(min_separation)
        self.min_speed = float(min_speed)
        self.saturation = float(saturation)
        if isinstance(ranges, str):
            if ranges not in SENSOR_RANGES:
                raise InvalidParameter("ranges", ranges,
                                       f"use one of {', '.join(SENSOR_RANGES)} or 6 numbers")
            ranges = SENSOR_RANGES[ranges]
        if ranges is not None:
            r = np.asarray(ranges, float)
            if r.shape != (6,) or not (np.isfinite(r).all() and (r > 0).all()):
                raise InvalidParameter("ranges", np.asarray(ranges).tolist(),
                                       "give 6 positive full-scale values [F1 F2 F3 M1 M2 M3] "
                                       "in N and N m")
            ranges = r
        self.ranges: np.ndarray | None = ranges
        self._stream = StreamState()

    def settings(self) -> dict[str, Any]:
        """JSON-able description of the estimator."""
        return {"geometry": self.geometry.as_dict(), "bands": self.bands.as_dict(),
                "environment": self.environment, "alpha": self.alpha, "beta": self.beta,
                "spin": self.spin, "window": self.window, "min_separation": self.min_separation,
                "ranges": None if self.ranges is None else self.ranges.tolist(),
                "saturation": self.saturation, "min_speed": self.min_speed}

    def reset(self) -> None:
        """Forget the streaming filter's past readings and the held friction direction."""
        self._stream.reset()

    def _smooth(self, w: np.ndarray) -> np.ndarray:
        if self.window == 1:
            return w
        c = np.cumsum(np.vstack([np.zeros((1, 6)), w]), axis=0)
        k = np.arange(1, len(w) + 1)
        lo = np.maximum(k - self.window, 0)
        return (c[k] - c[lo]) / (k - lo)[:, None]

    def _saturated(self, raw: np.ndarray) -> np.ndarray:
        if self.ranges is None:
            return np.zeros(len(raw), bool)
        return (np.abs(raw) >= self.saturation * self.ranges).any(axis=1)

    def _linear(self, w: np.ndarray, platform_acc: ArrayLike | None, ee_z_acc: ArrayLike,
                alpha: ArrayLike, beta: ArrayLike, motion: float) -> dict[str, Any]:
        """Forces of the paper (eq. 3-4 / 17-18 with the tilt), resultant and sense moments, for
        one friction direction."""
        geo = signed_geometry(self.geometry, motion)
        n = len(w)
        if self.environment == "static":
            ze = broadcast_series("ee_z_acc", ee_z_acc, n)
            F_R, M_R = w[:, 1], w[:, 5]                                            # eq. (9)-(10)
            load = geo.m * (geo.g + ze)
        else:
            F_R, M_R = resultant_spatial(w, geo, alpha=alpha, beta=beta,           # eq. (35)-(36)
                                         platform_acc=platform_acc)
            zp = broadcast_acceleration("platform_acc", platform_acc, n)[:, 2]
            load = geo.m * (geo.g + zp + broadcast_series("ee_z_acc", ee_z_acc, n))
        return {"geo": geo, "F_R": F_R, "M_R": M_R, "load": load}

    def _paper_forces(self, w: np.ndarray, geo: PairGeometry, theta: np.ndarray,
                      platform_acc: ArrayLike | None, ee_z_acc: ArrayLike, alpha: ArrayLike,
                      beta: ArrayLike, motion: float) -> tuple[np.ndarray, ...]:
        if self.environment == "static":
            f_a, f_b = forces_planar(w, geo, theta=theta, z_acc=ee_z_acc)          # eq. (1)-(4)
            plus, minus = moments_planar(f_a, f_b, geo)                            # eq. (5)-(6)
            return f_a, f_b, w[:, 5], plus, minus
        f_a, f_b = forces_spatial(w, geo, theta=theta, ee_z_acc=ee_z_acc,          # (15)-(18)
                                  alpha=alpha, beta=beta, platform_acc=platform_acc)
        measured, plus, minus = sense_moments_spatial(w, f_a, f_b, geo,            # (21)-(26)
                                                      spin=self.spin * motion, alpha=alpha,
                                                      beta=beta, platform_acc=platform_acc)
        return f_a, f_b, measured, plus, minus

    def _run(self, w_raw: np.ndarray, *, platform_acc: ArrayLike | None, ee_z_acc: ArrayLike,
             sensor_rotation: ArrayLike | None, motion: ArrayLike | None,
             ee_z_vel: ArrayLike | None, alpha: ArrayLike | None, beta: ArrayLike | None,
             smooth: Any, settings: dict[str, Any] | None) -> PairEstimate:
        geo0 = self.geometry
        n = len(w_raw)
        al = self.alpha if alpha is None else broadcast_series("alpha", alpha, n)
        be = self.beta if beta is None else broadcast_series("beta", beta, n)
        mot, moving = _motion(motion, ee_z_vel, n, self.min_speed)
        sat = self._saturated(w_raw)
        w = w_raw
        sin_t, cos_t = np.zeros(n), np.ones(n)
        if sensor_rotation is not None:
            Rs = check_rotations(sensor_rotation)
            if len(Rs) not in (1, n):
                raise InvalidParameter("sensor_rotation", Rs.shape,
                                       f"give one rotation or {n} of them")
            w = level_readings(w, geo0, Rs)
            # tilt of the sleeve axis F1 towards the contact-plane lateral n (rotation about m)
            n0, _ = contact_frame(np.broadcast_to(al, (n,)))
            e1 = np.broadcast_to(Rs[:, :, 0], (n, 3))
            sin_t, cos_t = np.einsum("ni,ni->n", e1, n0), e1[:, 2]
        w = smooth(w)
        theta = np.arctan2(sin_t, cos_t)
        parts = {}
        for sign in np.unique(mot):
            lin = self._linear(w, platform_acc, ee_z_acc, al, be, float(sign))
            paper = self._paper_forces(w, lin["geo"], theta, platform_acc, ee_z_acc, al, be,
                                       float(sign))
            parts[float(sign)] = (lin, paper)

        def pick(get: Any) -> np.ndarray:
            if len(parts) == 1:
                return get(next(iter(parts.values())))
            up, down = get(parts[1.0]), get(parts[-1.0])
            sel = (mot > 0).reshape((n,) + (1,) * (np.ndim(up) - 1))
            return np.where(sel, up, down)

        F_R, M_R = pick(lambda p: p[0]["F_R"]), pick(lambda p: p[0]["M_R"])
        load = pick(lambda p: p[0]["load"])
        f_a_eq, f_b_eq = pick(lambda p: p[1][0]), pick(lambda p: p[1][1])
        measured, plus, minus = (pick(lambda p, i=i: p[1][i]) for i in (2, 3, 4))
        if np.ndim(measured) == 1:
            sep = np.abs(plus - minus)
        else:
            sep = np.linalg.norm(plus - minus, axis=1)
        sense, ident = sense_from_moments(measured, plus, minus, sep,              # eq. (7)-(8),
                                          min_separation=self.min_separation)      # (27)-(33)
        d = d_value(F_R, M_R, geo0, motion=mot)                                    # eq. (12), (34)
        b = self.bands
        state = classify_d(F_R, M_R, d, b)
        force_state = classify_forces(f_a_eq, f_b_eq, b.min_force)
        # a two-point contact near eq. 14's ratio puts F_R and M_R inside the null bands, but
        # the friction it makes (F1) does not vanish: the force-based approach sees it
        state = np.where((state == "null") & (force_state == "two_point") & (sense != 0),
                         "two_point", state)
        # lateral contact force along n in world axes (mu-free): F2 c + (F1 + load) s, tilted
        lateral = F_R * cos_t + (w[:, 0] + load) * sin_t
        f_a, f_b = forces_mu_free(lateral, M_R, state, sense, geo0, sin_theta=sin_t,
                                  cos_theta=cos_t, motion=mot)
        state = np.where(sat, SATURATED, state)
        action, translation, rotation = controller_actions(state, F_R, f_a, f_b, d, sense)
        return PairEstimate(state=state, d_value=d, F_R=F_R, M_R=M_R, f_a=f_a, f_b=f_b,
                            sense=sense, identifiable=ident, force_state=force_state,
                            action=action, translation=translation, rotation=rotation,
                            f_a_eq=f_a_eq, f_b_eq=f_b_eq, theta=theta, motion=mot,
                            moving=moving, saturated=sat, settings=settings or {})

    def estimate(self, readings: ArrayLike, *, platform_acc: ArrayLike | None = None,
                 ee_z_acc: ArrayLike = 0.0, sensor_rotation: ArrayLike | None = None,
                 motion: ArrayLike | None = None, ee_z_vel: ArrayLike | None = None,
                 alpha: ArrayLike | None = None, beta: ArrayLike | None = None) -> PairEstimate:
        """Estimate a whole log (the streaming filter state is neither used nor changed).

        Args:
            readings: F/T readings ``[F1, F2, F3, M1, M2, M3]``, (N, 6), sensor axes (N, N m).
            platform_acc: Platform accelerations (N, 3) or (3,), world axes, m/s^2 (dynamic).
            ee_z_acc: End-effector height acceleration ``Z_e''`` relative to the platform, m/s^2.
            sensor_rotation: World rotation of the sensor axes (N, 3, 3) or (3, 3), e.g. from
                ``robot.dynamics.frame_placement_batch``. Given, the weight a tilt leaks into
                ``F2, F3, M1..M3`` is removed first (:func:`.model.level_readings`; ours, the
                paper neglects it with ``theta ~ 0``) and the tilt ``theta`` enters eq. (1)-(2),
                (15)-(16) and the split of the forces.
            motion: Sign of the sleeve's axial motion, +1 up (default, the paper's) or -1 down,
                scalar or (N,): it sets the direction of the sliding friction.
            ee_z_vel: Instead of ``motion``: the sleeve's axial velocity relative to the shaft
                (N,), m/s; below ``min_speed`` the last direction is held.
            alpha, beta: Per-sample contact-plane angle and sensor turn (N,), rad (dynamic).
        """
        w = as_readings(readings, "readings")
        return self._run(w, platform_acc=platform_acc, ee_z_acc=ee_z_acc,
                         sensor_rotation=sensor_rotation, motion=motion, ee_z_vel=ee_z_vel,
                         alpha=alpha, beta=beta, smooth=self._smooth, settings=self.settings())

    def update(self, reading: ArrayLike, *, platform_acc: ArrayLike | None = None,
               ee_z_acc: float = 0.0, sensor_rotation: ArrayLike | None = None,
               motion: ArrayLike | None = None, ee_z_vel: ArrayLike | None = None,
               alpha: ArrayLike | None = None, beta: ArrayLike | None = None) -> dict[str, Any]:
        """Estimate one new sample of a stream; returns :meth:`PairEstimate.sample` of it.

        Arguments as :meth:`estimate`, for one sample (``reading`` (6,), rotation (3, 3)).
        Evaluated in plain floats (:mod:`.stream`, about 50x faster than the batch code on one
        sample); equal to the batch estimate of the same samples.
        """
        return update_sample(self, self._stream, reading, platform_acc=platform_acc,
                             ee_z_acc=ee_z_acc, sensor_rotation=sensor_rotation, motion=motion,
                             ee_z_vel=ee_z_vel, alpha=alpha, beta=beta)


def estimate_pair(readings: ArrayLike, geometry: PairGeometry | None = None,
                  bands: PairBands | None = None, *, environment: str = "static",
                  alpha: float = 0.0, beta: float = 0.0, spin: float = 1.0, window: int = 1,
                  min_separation: float = 0.05, ranges: ArrayLike | None = None,
                  saturation: float = 0.98, min_speed: float = 1e-4,
                  platform_acc: ArrayLike | None = None, ee_z_acc: ArrayLike = 0.0,
                  sensor_rotation: ArrayLike | None = None, motion: ArrayLike | None = None,
                  ee_z_vel: ArrayLike | None = None) -> PairEstimate:
    """One-call batch estimate: ``PairEstimator(geometry, bands, ...).estimate(readings, ...)``.

    The estimator's settings (``environment`` ... ``min_speed``) are those of
    :class:`PairEstimator`; ``platform_acc``, ``ee_z_acc``, ``sensor_rotation``, ``motion`` and
    ``ee_z_vel`` go to :meth:`PairEstimator.estimate`.
    """
    est = PairEstimator(geometry, bands, environment=environment, alpha=alpha, beta=beta,
                        spin=spin, window=window, min_separation=min_separation, ranges=ranges,
                        saturation=saturation, min_speed=min_speed)
    return est.estimate(readings, platform_acc=platform_acc, ee_z_acc=ee_z_acc,
                        sensor_rotation=sensor_rotation, motion=motion, ee_z_vel=ee_z_vel)


__all__ = ["ACTIONS", "ENVIRONMENTS", "SATURATED", "SENSOR_RANGES", "STATES", "PairEstimate",
           "PairEstimator",
           "classify_d", "classify_forces", "controller_actions", "estimate_pair"]
