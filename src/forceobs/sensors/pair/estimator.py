"""Hybrid contact-state estimator of a cylindrical pair (paper 000, sec. 4-6, Table 1).

The d_value decides the contact type, the force-based approach adds the contact forces and the
misalignment's sense; Table 1 gives the correction: ``translation`` in N along the contact-plane
lateral ``n``, ``rotation`` in N m about its normal ``m``. Bands, conventions: docs/pair.md.
The per-sample code is :mod:`.stream`; :meth:`PairEstimator.estimate` runs it over a log.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from forceobs.errors import InvalidParameter
from forceobs.sensors.pair.bands import PairBands
from forceobs.sensors.pair.model import (
    AMBIGUOUS,
    STATES,
    PairGeometry,
    broadcast_acceleration,
    check_rotations,
)
from forceobs.sensors.pair.static import (
    as_readings,
    broadcast_series,
)
from forceobs.sensors.pair.stream import (
    StreamState,
    action_of,
    estimate_sample,
    state_from_d,
    state_from_forces,
    update_sample,
)

ENVIRONMENTS = ("static", "dynamic")
#: State of a sample whose reading reached the sensor's range (its numbers are clipped).
SATURATED = "saturated"
_LABELS = np.array((*STATES, AMBIGUOUS, SATURATED))
_FIELDS = ("state", "d_value", "F_R", "M_R", "f_a", "f_b", "sense", "identifiable",
           "force_state", "action", "translation", "rotation", "f_a_eq", "f_b_eq", "theta",
           "motion", "moving", "saturated")
_DTYPES: dict[str, Any] = {**dict.fromkeys(_FIELDS, float), "state": _LABELS.dtype,
                           "force_state": _LABELS.dtype, "action": "<U19", "sense": int,
                           "identifiable": bool, "moving": bool, "saturated": bool}
ACTIONS = ("none", "translate", "translate_rotate", "translate_resultant")


@dataclass
class PairEstimate:
    """Per-sample output of the hybrid estimator (arrays of length N; docs/pair.md).

    Attributes:
        state: ``null``, ``single``, ``line``, ``two_point`` or ``ambiguous``.
        d_value: Line of action of the resultant below the sensor origin, m (NaN when undefined).
        F_R, M_R: Resultant contact force (N) and moment (N m) on the contact plane.
        f_a, f_b: Contact forces at A and B, N, without mu (:func:`.static.forces_mu_free`).
        sense: Misalignment sense from the moments, +1/-1, 0 when not identifiable.
        identifiable: False where the computed moments coincide (``f_a = -f_b``, eq. 8, 33).
        force_state: State of the force-based approach alone (``single`` = single or line).
        action: ``none``, ``translate``, ``translate_rotate`` or ``translate_resultant``.
        translation, rotation: Corrections, N along the lateral ``n``, N m about the normal ``m``.
        f_a_eq, f_b_eq: The paper's force-based forces, N (eq. 1-4 or 15-18; they need mu).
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
        return {n: getattr(self, n)[k].item() for n in _FIELDS}

    def arrays(self) -> dict[str, np.ndarray]:
        """The per-sample arrays by name (for ``numpy.savez``)."""
        return {k: v for k, v in self.__dict__.items() if isinstance(v, np.ndarray)}


def classify_d(F_R: ArrayLike, M_R: ArrayLike, d_value: ArrayLike, bands: PairBands
               ) -> np.ndarray:
    """Contact type (N,) from the resultant (N, N m) and the d_value (m), sec. 3
    (:func:`.stream.state_from_d` on each sample)."""
    F, M, d = (np.atleast_1d(np.asarray(x, float)) for x in (F_R, M_R, d_value))
    return np.array([state_from_d(*x, bands) for x in zip(F.tolist(), M.tolist(), d.tolist(),
                                                           strict=True)], dtype=_LABELS.dtype)


def classify_forces(f_a: ArrayLike, f_b: ArrayLike, min_force: float) -> np.ndarray:
    """Force-based contact type alone (sec. 2.2): both small -> null, one -> single, both -> two."""
    a, b = (np.atleast_1d(np.asarray(x, float)).tolist() for x in (f_a, f_b))
    return np.array([state_from_forces(x, y, min_force) for x, y in zip(a, b, strict=True)],
                    dtype=_LABELS.dtype)


def controller_actions(state: ArrayLike, F_R: ArrayLike, f_a: ArrayLike, f_b: ArrayLike,
                       d_value: ArrayLike, sense: ArrayLike
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Controller actions of Table 1 (paper 000), :func:`.stream.action_of` on each sample.

    Returns:
        ``action`` (N,) names, ``translation`` (N,) in N along ``n``, ``rotation`` (N,) in N m
        about ``m``. Two-point contact without an identified sense is treated as ambiguous.
    """
    st = np.atleast_1d(np.asarray(state, dtype=str)).tolist()
    F, fa, fb, d = (np.atleast_1d(np.asarray(x, float)).tolist()
                    for x in (F_R, f_a, f_b, d_value))
    se = np.atleast_1d(np.asarray(sense, int)).tolist()
    rows = [action_of(*x) for x in zip(st, F, fa, fb, d, se, strict=True)]
    action = np.array([r[0] for r in rows], dtype="<U19")
    return action, np.array([r[1] for r in rows], float), np.array([r[2] for r in rows], float)


#: Full-scale ranges ``[F1, F2, F3, M1, M2, M3]`` (N, N m) of common sensors, ``F1`` being the
#: sensor's own z axis (along the sleeve). ATI Mini45 calibrations SI-580-20 and SI-290-10.
SENSOR_RANGES = {
    "mini45": (1160.0, 580.0, 580.0, 20.0, 20.0, 20.0),
    "mini45-si-290-10": (580.0, 290.0, 290.0, 10.0, 10.0, 10.0),
}


class PairEstimator:
    """Hybrid contact-state estimator, on whole logs (:meth:`estimate`) or streams (:meth:`update`).

    Args:
        bands: Classifier tolerances (default :meth:`PairBands.default`).
        environment: ``static`` (planar, eq. 3-6, 12) or ``dynamic`` (spatial, eq. 17-18, 21-30,
            34-36).
        alpha, beta: Contact-plane angle and sensor turn, rad (planar: 0).
        spin: Sign of the tool's axial rotation in the tangential friction (dynamic, eq. 20-26).
        window: Causal moving average over this many readings (1: raw data).
        min_separation: Sense identification margin ``|M(+) - M(-)|`` in N m.
        ranges: Full-scale ranges ``[F1, F2, F3, M1, M2, M3]`` (N, N m) or a :data:`SENSOR_RANGES`
            name; readings beyond ``saturation`` (0.98) of a range get the state ``saturated``.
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

    def estimate(self, readings: ArrayLike, *, platform_acc: ArrayLike | None = None,
                 ee_z_acc: ArrayLike = 0.0, sensor_rotation: ArrayLike | None = None,
                 motion: ArrayLike | None = None, ee_z_vel: ArrayLike | None = None,
                 alpha: ArrayLike | None = None, beta: ArrayLike | None = None) -> PairEstimate:
        """Estimate a whole log (the streaming filter state is neither used nor changed).

        Args:
            readings: ``[F1, F2, F3, M1, M2, M3]``, (N, 6), sensor axes (N, N m).
            platform_acc: Platform accelerations (N, 3) or (3,), world axes, m/s^2 (dynamic).
            ee_z_acc: End-effector height acceleration ``Z_e''`` relative to the platform, m/s^2.
            sensor_rotation: World rotation of the sensor axes (N, 3, 3) or (3, 3): the weight a
                tilt leaks is removed first (:func:`.model.level_readings`; ours) and ``theta``
                enters eq. (1)-(2), (15)-(16) and the force split.
            motion: Axial motion, +1 up (default, the paper's) or -1 down, scalar or (N,).
            ee_z_vel: Instead of ``motion``: axial velocity relative to the shaft (N,), m/s.
            alpha, beta: Per-sample contact-plane angle and sensor turn (N,), rad (dynamic).
        """
        w = as_readings(readings, "readings")
        n = len(w)
        al = broadcast_series("alpha", self.alpha if alpha is None else alpha, n).tolist()
        be = broadcast_series("beta", self.beta if beta is None else beta, n).tolist()
        ze = broadcast_series("ee_z_acc", ee_z_acc, n).tolist()
        acc = (np.zeros((n, 3)) if platform_acc is None
               else broadcast_acceleration("platform_acc", platform_acc, n)).tolist()
        if ee_z_vel is None:
            mot = broadcast_series("motion", 1.0 if motion is None else motion, n)
            if not np.isin(mot, (-1.0, 1.0)).all():
                raise InvalidParameter("motion", float(mot[~np.isin(mot, (-1.0, 1.0))][0]),
                                       "give +1 (sleeve moving up) or -1 (down) per sample, or "
                                       "the axial velocity ee_z_vel")
            mots, vel = mot.tolist(), [None] * n
        else:
            # the velocity decides; before the first motion the first given direction holds
            first = 1.0 if motion is None else float(np.atleast_1d(motion)[0])
            mots, vel = [first] * n, broadcast_series("ee_z_vel", ee_z_vel, n).tolist()
        rot: list[Any] = [None] * n
        if sensor_rotation is not None:
            Rs = check_rotations(sensor_rotation)
            if len(Rs) not in (1, n):
                raise InvalidParameter("sensor_rotation", Rs.shape,
                                       f"give one rotation or {n} of them")
            rot = np.broadcast_to(Rs, (n, 3, 3)).tolist()
        st = StreamState()                 # the batch is the stream run over the samples
        rows = [estimate_sample(self, st, *x) for x in zip(
            w.tolist(), al, be, ze, acc, rot, vel, mots, strict=True)]
        return PairEstimate(**{k: np.array([r[k] for r in rows], dtype=_DTYPES[k])
                               for k in _FIELDS}, settings=self.settings())

    def update(self, reading: ArrayLike, *, platform_acc: ArrayLike | None = None,
               ee_z_acc: float = 0.0, sensor_rotation: ArrayLike | None = None,
               motion: ArrayLike | None = None, ee_z_vel: ArrayLike | None = None,
               alpha: ArrayLike | None = None, beta: ArrayLike | None = None) -> dict[str, Any]:
        """Estimate one new sample of a stream; returns :meth:`PairEstimate.sample` of it.

        Arguments as :meth:`estimate`, for one sample (``reading`` (6,), rotation (3, 3)).
        The batch :meth:`estimate` runs the same code (:func:`.stream.estimate_sample`) over
        its samples.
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
