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

import collections
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...errors import InvalidParameter
from .bands import PairBands
from .dynamic import forces_spatial, resultant_spatial, sense_moments_spatial
from .model import AMBIGUOUS, STATES, PairGeometry, _accel, level_readings
from .static import (
    _per_sample,
    as_readings,
    d_value,
    forces_planar,
    moments_planar,
    sense_from_moments,
)

ENVIRONMENTS = ("static", "dynamic")
_LABELS = np.array((*STATES, AMBIGUOUS))
ACTIONS = ("none", "translate", "translate_rotate", "translate_resultant")


@dataclass
class PairEstimate:
    """Per-sample output of the hybrid estimator (arrays of length N).

    Attributes:
        state: Contact type: ``null``, ``single``, ``line``, ``two_point`` or ``ambiguous``.
        d_value: Line of action of the resultant below the sensor origin, m (NaN when undefined).
        F_R, M_R: Resultant contact force (N) and moment (N m) on the contact plane.
        f_a, f_b: Force-based contact forces at A and B, N (eq. 3-4 or 17-18).
        sense: Misalignment sense from the moments, +1/-1, 0 when not identifiable.
        identifiable: False where the computed moments coincide (``f_a = -f_b``, eq. 8, 33).
        force_state: Contact type of the force-based approach alone (``single`` = single or line).
        action: ``none``, ``translate``, ``translate_rotate`` or ``translate_resultant``.
        translation: Translational correction, N along the contact-plane lateral ``n``.
        rotation: Rotational correction, N m about the contact-plane normal ``m``.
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
    settings: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.state)

    def sample(self, k: int) -> dict[str, Any]:
        """One sample as a dict of scalars."""
        names = ("state", "d_value", "F_R", "M_R", "f_a", "f_b", "sense", "identifiable",
                 "force_state", "action", "translation", "rotation")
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
        two, "translate_rotate", "translate_resultant")))              # else: along the resultant
    fmin = np.minimum(np.clip(fa, 0, None), np.clip(fb, 0, None))
    translation = np.where(null, 0.0, np.where(two, np.sign(F) * fmin, F))
    lever = np.where(np.isfinite(d), np.abs(d), 0.0)
    rotation = np.where(two, -sense * np.abs(fa - fb) * lever, 0.0)
    return action, translation, rotation


class PairEstimator:
    """Hybrid contact-state estimator, on whole logs (:meth:`estimate`) or streams (:meth:`update`).

    Args:
        geometry: The pair (default: the paper's rig).
        bands: Classifier tolerances (default :meth:`PairBands.default`).
        environment: ``static`` (planar, eq. 3-6 and 12) or ``dynamic`` (spatial, eq. 17-18,
            21-30, 34-36).
        alpha, beta: Contact-plane angle and sensor turn, rad (the planar case uses 0).
        spin: Sign of the tool's axial rotation in the tangential friction (dynamic, eq. 20-26).
        window: Causal moving average over this many readings before estimating (1: raw data).
        min_separation: Sense identification margin ``|M(+) - M(-)|`` in N m.
    """

    def __init__(self, geometry: PairGeometry | None = None, bands: PairBands | None = None, *,
                 environment: str = "static", alpha: float = 0.0, beta: float = 0.0,
                 spin: float = 1.0, window: int = 1, min_separation: float = 0.05) -> None:
        if environment not in ENVIRONMENTS:
            raise InvalidParameter("environment", environment,
                                   f"use one of {', '.join(ENVIRONMENTS)}")
        if int(window) != window or window < 1:
            raise InvalidParameter("window", window, "give a whole number of samples >= 1")
        for name, v in (("alpha", alpha), ("beta", beta), ("spin", spin),
                        ("min_separation", min_separation)):
            if not np.isfinite(v):
                raise InvalidParameter(name, v, "must be a finite number")
        self.geometry = geometry or PairGeometry()
        self.bands = bands or PairBands.default(self.geometry)
        self.environment = environment
        self.alpha, self.beta, self.spin = float(alpha), float(beta), float(spin)
        self.window = int(window)
        self.min_separation = float(min_separation)
        self._buffer: collections.deque[np.ndarray] = collections.deque(maxlen=self.window)
        self._map: tuple | None = None

    def settings(self) -> dict[str, Any]:
        """JSON-able description of the estimator."""
        return {"geometry": self.geometry.as_dict(), "bands": self.bands.as_dict(),
                "environment": self.environment, "alpha": self.alpha, "beta": self.beta,
                "spin": self.spin, "window": self.window, "min_separation": self.min_separation}

    def reset(self) -> None:
        """Forget the streaming filter's past readings."""
        self._buffer.clear()

    def _smooth(self, w: np.ndarray) -> np.ndarray:
        if self.window == 1:
            return w
        c = np.cumsum(np.vstack([np.zeros((1, 6)), w]), axis=0)
        k = np.arange(1, len(w) + 1)
        lo = np.maximum(k - self.window, 0)
        return (c[k] - c[lo]) / (k - lo)[:, None]

    def _linear(self, w: np.ndarray, platform_acc: object, ee_z_acc: object) -> np.ndarray:
        """The part of the estimate that is affine in the readings and accelerations, (N, 4 + 3k):
        ``f_a, f_b, F_R, M_R``, then the measured, ``+theta`` and ``-theta`` moments (k each)."""
        geo = self.geometry
        if self.environment == "static":
            f_a, f_b = forces_planar(w, geo, z_acc=ee_z_acc)                       # eq. (3)-(4)
            F_R, M_R = w[:, 1], w[:, 5]                                            # eq. (9)-(10)
            plus, minus = moments_planar(f_a, f_b, geo)                            # eq. (5)-(6)
            moments = [M_R, plus, minus]
        else:
            kw = {"alpha": self.alpha, "beta": self.beta, "platform_acc": platform_acc}
            f_a, f_b = forces_spatial(w, geo, ee_z_acc=ee_z_acc, **kw)             # eq. (17)-(18)
            F_R, M_R = resultant_spatial(w, geo, **kw)                             # eq. (35)-(36)
            moments = sense_moments_spatial(w, f_a, f_b, geo, spin=self.spin, **kw)  # (21)-(26)
        return np.column_stack([f_a, f_b, F_R, M_R, *moments])

    def _affine_map(self) -> tuple[np.ndarray, np.ndarray]:
        """``(c, A)`` with ``_linear(x) = c + x A`` for one sample ``x = [reading (6),
        platform_acc (3), ee_z_acc]``, found by evaluating the batch code on the unit vectors
        (cached; recomputed when the geometry or an angle changes)."""
        key = (self.geometry, self.environment, self.alpha, self.beta, self.spin)
        if self._map is None or self._map[0] != key:
            X = np.vstack([np.zeros(10), np.eye(10)])
            Y = self._linear(X[:, :6], X[:, 6:9], X[:, 9])
            self._map = (key, Y[0], Y[1:] - Y[0])
        return self._map[1], self._map[2]

    def _finish(self, lin: np.ndarray, settings: dict[str, Any] | None) -> PairEstimate:
        """Classification and actions from the columns of :meth:`_linear`."""
        b = self.bands
        f_a, f_b, F_R, M_R = (lin[:, i] for i in range(4))
        k = (lin.shape[1] - 4) // 3
        measured, plus, minus = lin[:, 4:4 + k], lin[:, 4 + k:4 + 2 * k], lin[:, 4 + 2 * k:]
        sense, ident = sense_from_moments(measured, plus, minus,                   # eq. (7)-(8),
                                          np.linalg.norm(plus - minus, axis=1),    # (27)-(33)
                                          min_separation=self.min_separation)
        d = d_value(F_R, M_R, self.geometry)                                       # eq. (12), (34)
        state = classify_d(F_R, M_R, d, b)
        action, translation, rotation = controller_actions(state, F_R, f_a, f_b, d, sense)
        return PairEstimate(state=state, d_value=d, F_R=F_R, M_R=M_R, f_a=f_a, f_b=f_b,
                            sense=sense, identifiable=ident,
                            force_state=classify_forces(f_a, f_b, b.min_force), action=action,
                            translation=translation, rotation=rotation, settings=settings or {})

    def estimate(self, readings: object, *, platform_acc: object = None,
                 ee_z_acc: object = 0.0, sensor_rotation: object = None) -> PairEstimate:
        """Estimate a whole log (the streaming filter state is neither used nor changed).

        Args:
            readings: F/T readings ``[F1, F2, F3, M1, M2, M3]``, (N, 6), sensor axes (N, N m).
            platform_acc: Platform accelerations (N, 3) or (3,), world axes, m/s^2 (dynamic).
            ee_z_acc: End-effector height acceleration ``Z_e''`` relative to the platform, m/s^2.
            sensor_rotation: World rotation of the sensor axes (N, 3, 3) or (3, 3), e.g. from
                ``robot.dynamics.frame_placement_batch``. Given, the weight a tilt leaks into
                ``F2, F3, M1..M3`` is removed first (:func:`.model.level_readings`; ours, the
                paper neglects it with ``theta ~ 0``).
        """
        w = as_readings(readings, "readings")
        if sensor_rotation is not None:
            w = level_readings(w, self.geometry, sensor_rotation)
        lin = self._linear(self._smooth(w), platform_acc, ee_z_acc)
        return self._finish(lin, self.settings())

    def update(self, reading: object, *, platform_acc: object = None,
               ee_z_acc: float = 0.0, sensor_rotation: object = None) -> dict[str, Any]:
        """Estimate one new sample of a stream; returns :meth:`PairEstimate.sample` of it.

        Arguments as :meth:`estimate`, for one sample (``reading`` (6,), rotation (3, 3)).
        """
        w = as_readings(reading, "reading")
        if len(w) != 1:
            raise InvalidParameter("reading", w.shape, "update() takes one reading (6,)")
        if sensor_rotation is not None:
            w = level_readings(w, self.geometry, sensor_rotation)
        self._buffer.append(w[0])
        avg = sum(self._buffer) / len(self._buffer)
        acc = _accel("platform_acc", platform_acc, 1)[0]
        ze = _per_sample("ee_z_acc", ee_z_acc, 1)
        c, A = self._affine_map()           # the batch equations as one (10, m) map: no per-call
        lin = c + np.concatenate([avg, acc, ze]) @ A           # numpy overhead of the pipeline
        return self._finish(lin[None, :], None).sample(0)


def estimate_pair(readings: object, geometry: PairGeometry | None = None,
                  bands: PairBands | None = None, **options: Any) -> PairEstimate:
    """One-call batch estimate: ``PairEstimator(geometry, bands, **options).estimate(readings)``.

    ``platform_acc``, ``ee_z_acc``, ``sensor_rotation`` in ``options`` go to
    :meth:`PairEstimator.estimate`.
    """
    acc = {k: options.pop(k) for k in ("platform_acc", "ee_z_acc", "sensor_rotation")
           if k in options}
    return PairEstimator(geometry, bands, **options).estimate(readings, **acc)


__all__ = ["ACTIONS", "ENVIRONMENTS", "STATES", "PairEstimate", "PairEstimator",
           "classify_d", "classify_forces", "controller_actions", "estimate_pair"]
