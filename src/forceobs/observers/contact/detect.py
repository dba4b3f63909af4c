"""Contact detection with residual thresholds that know the model is wrong (docs/detection.md).

On contact-free motion the momentum residual of a perfect model is only noise. A real model is
wrong, and the residual then carries the model error, which moves with the motion: large when the
arm accelerates through its heavy joints, or when a joint stands still and holds any friction
between ``-Fc`` and ``Fc``. A constant threshold is either blind during quiet phases or raises
false alarms during fast ones. :func:`thresholds` bounds the model error sample by sample:

- inertial parameters (each link's spatial inertia within ``+-mass``, the rotor inertias within
  ``+-armature``): the residual is linear in them, so the error is ``sum_k c_k dr_k(t)`` with
  ``dr_k`` the observer's response to that part alone (:func:`~forceobs.identification.
  superposition.part_responses`); ``|sum c_k dr_k| <= sum |c_k| |dr_k|``;
- friction (``Fc``, ``Fv``, ``F0`` within their bands, and a stuck joint holding any friction in
  ``[-(Fc + dFc), Fc + dFc]``): a per-sample bound ``b(t) >= 0`` of the friction torque error. The
  observer's filter has a positive impulse response, so the residual error is at most the
  filtered ``b`` (the same recursion as the residual);
- noise measured on free motion: the per-joint noise of the residual times ``n_sigma``.

:func:`detect_in_residual` raises an alarm where any joint's residual leaves its bound for
``min_samples`` consecutive samples; alarms closer than ``merge`` s are one event.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from forceobs.errors import ForceobsError, InvalidParameter
from forceobs.friction import load_friction
from forceobs.friction.law import CoulombViscous, FrictionModel
from forceobs.io.log import JointLog
from forceobs.observers.momentum import (
    METHODS,
    FrictionSpec,
    MomentumTerms,
    estimate_residual,
    filter_residual,
    gains_vector,
    momentum_increments,
    trapezoid,
)

if TYPE_CHECKING:
    from forceobs.model.robot import Robot

#: Normal-distribution factor turning a median absolute deviation into a standard deviation.
MAD_TO_SIGMA = 1.4826


def band_values(name: str, value: ArrayLike, n: int, unit: str) -> np.ndarray:
    """``value`` (one number, or one per joint) as ``n`` non-negative finite band values."""
    a = np.asarray(value, float)
    a = np.full(n, float(a)) if a.ndim == 0 else a.copy()
    if a.shape != (n,) or not np.isfinite(a).all() or (a < 0).any():
        raise InvalidParameter(name, value, f"give one number >= 0 or {n} of them ({unit})")
    return a


@dataclass
class Uncertainty:
    """How wrong the observer's model may be: half-widths of the parameter bands.

    Relative bands are fractions of the model's value (0.1 = +-10 %); absolute ones are in the
    parameter's unit and add to the relative ones. Scalars apply to every joint (or link).

    Attributes:
        coulomb: Coulomb friction ``Fc`` band, fraction.
        viscous: Viscous friction ``Fv`` band, fraction.
        mass: Each link's spatial inertia (mass, first moment and rotational inertia scaled
            together), fraction, one value or one per joint body.
        armature: Rotor inertias (``model.armature``), fraction.
        payload: The payload's spatial inertia, fraction: the inertia of a ``payload*`` frame
            (e.g. ulna7's 1 kg, not part of ``mass``), else a point mass of ``payload_mass`` kg
            at the tool frame that the model may miss (``payload=1`` with ``payload_mass=2``:
            up to 2 kg unknown at the tool).
        coulomb_abs: Absolute ``Fc`` band in N m (e.g. an identification interval).
        viscous_abs: Absolute ``Fv`` band in N m s/rad.
        offset: Absolute band of the constant friction offset ``F0`` in N m.
        stiction: A joint slower than ``still_velocity`` may hold any friction in
            ``[-(Fc + dFc), Fc + dFc]`` (static friction is not a function of the velocity);
            a faster one feels the full ``Fc`` where a smoothed sign gives ``Fc |s(v)|``.
        still_velocity: Speed in rad/s (m/s) under which a joint counts as stuck.
    """

    coulomb: ArrayLike = 0.1
    viscous: ArrayLike = 0.1
    mass: ArrayLike = 0.05
    armature: ArrayLike = 0.1
    payload: float = 0.0
    coulomb_abs: ArrayLike = 0.0
    viscous_abs: ArrayLike = 0.0
    offset: ArrayLike = 0.0
    stiction: bool = True
    still_velocity: float = 0.01

    def __post_init__(self) -> None:
        if not (np.isfinite(self.payload) and self.payload >= 0):
            raise InvalidParameter("payload", self.payload, "must be a fraction >= 0")
        if not (np.isfinite(self.still_velocity) and self.still_velocity >= 0):
            raise InvalidParameter("still_velocity", self.still_velocity,
                                   "must be a finite speed >= 0 (rad/s)")

    @classmethod
    def from_intervals(cls, friction_file: str | Path | dict, robot: Robot, *,
                       mass: ArrayLike = 0.05, armature: ArrayLike = 0.1,
                       **kw: Any) -> Uncertainty:
        """Friction bands from the 95 % intervals ``forceobs identify`` writes in its JSON.

        The half-width of each interval (the larger side) becomes the absolute band of that
        parameter; the relative friction bands are zero. Inertial bands as given.

        Raises:
            ForceobsError: The file has no ``identification`` section or misses a joint.
        """
        from forceobs.io.files import read_json_object

        data = friction_file if isinstance(friction_file, dict) else \
            read_json_object(friction_file, "friction file")
        joints = (data.get("identification") or {}).get("joints")
        nominal = data.get("joints") or {}
        if not isinstance(joints, dict):
            raise ForceobsError(f"{friction_file}: no 'identification' intervals; give the JSON "
                                "written by `forceobs identify`, or relative bands instead")
        half: dict[str, list[float]] = {"Fc": [], "Fv": [], "F0": []}
        for name in robot.dof_names:
            if name not in joints:
                raise ForceobsError(f"{friction_file}: no intervals for joint {name!r}; it has "
                                    f"{sorted(joints)}")
            for p in half:
                ci = joints[name].get(f"{p}_ci")
                value = float((nominal.get(name) or {}).get(p, 0.0))
                half[p].append(0.0 if ci is None else
                               max(abs(float(ci[1]) - value), abs(value - float(ci[0]))))
        return cls(coulomb=0.0, viscous=0.0, mass=mass, armature=armature,
                   coulomb_abs=np.array(half["Fc"]), viscous_abs=np.array(half["Fv"]),
                   offset=np.array(half["F0"]), **kw)

    def scaled(self, factor: float) -> Uncertainty:
        """Every band times ``factor`` (the stuck-joint friction ``Fc`` itself is not a band)."""
        if not (np.isfinite(factor) and factor >= 0):
            raise InvalidParameter("factor", factor, "must be a finite number >= 0")
        mul = lambda x: np.asarray(x, float) * factor  # noqa: E731
        return Uncertainty(mul(self.coulomb), mul(self.viscous), mul(self.mass),
                           mul(self.armature), float(self.payload * factor),
                           mul(self.coulomb_abs), mul(self.viscous_abs), mul(self.offset),
                           self.stiction, self.still_velocity)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (arrays as lists)."""
        conv = lambda x: np.asarray(x, float).tolist()  # noqa: E731
        return {"coulomb": conv(self.coulomb), "viscous": conv(self.viscous),
                "mass": conv(self.mass), "armature": conv(self.armature),
                "payload": float(self.payload),
                "coulomb_abs": conv(self.coulomb_abs), "viscous_abs": conv(self.viscous_abs),
                "offset": conv(self.offset), "stiction": bool(self.stiction),
                "still_velocity": float(self.still_velocity)}


@dataclass
class Thresholds:
    """Per-joint, per-sample bounds of the contact-free residual.

    Attributes:
        bound: Total bound (N, nv) in N m: ``model + noise``.
        model: Model-error part (N, nv) in N m.
        parts: The model-error bound split by source (``friction``, ``stiction``, ``mass``
            (links and payload), ``armature``), each (N, nv) in N m; they add up to
            :attr:`model`.
        noise: Noise part per joint (nv,) in N m (``n_sigma`` times :attr:`sigma`).
        sigma: Standard deviation of the residual's noise per joint (nv,) in N m.
        t: Time in s (N,).
        settings: What produced the bounds (uncertainty, gain, noise source).
    """

    bound: np.ndarray
    model: np.ndarray
    parts: dict[str, np.ndarray]
    noise: np.ndarray
    sigma: np.ndarray
    t: np.ndarray
    settings: dict[str, Any] = field(default_factory=dict)


@dataclass
class Detection:
    """Where the residual leaves its bounds.

    Attributes:
        detected: Contact flag per sample (N,).
        onset: Sample index of the first alarm of each event (E,).
        end: Sample index one past the last alarm of each event (E,).
        ratio: ``|r| / bound`` per sample and joint (N, nv); > 1 is outside.
        joint: Joint (velocity index) with the largest ratio per sample (N,), -1 when none.
        t: Time in s (N,).
        bound: The bounds used (N, nv) in N m.
    """

    detected: np.ndarray
    onset: np.ndarray
    end: np.ndarray
    ratio: np.ndarray
    joint: np.ndarray
    t: np.ndarray
    bound: np.ndarray

    @property
    def events(self) -> list[tuple[float, float]]:
        """``(start, end)`` times in s of each event (end: the last alarm sample)."""
        return [(float(self.t[a]), float(self.t[b - 1])) for a, b in zip(self.onset, self.end,
                                                                           strict=True)]


@dataclass
class FrictionBands:
    """The friction bands resolved per joint: nominal ``Fc, Fv`` and half-widths, N m (s/rad)."""

    model: CoulombViscous | None
    Fc: np.ndarray
    Fv: np.ndarray
    dFc: np.ndarray
    dFv: np.ndarray
    dF0: np.ndarray
    stiction: bool
    still_velocity: float

    @classmethod
    def resolve(cls, friction: FrictionModel | None, nv: int, unc: Uncertainty
                ) -> FrictionBands:
        rel_c = band_values("coulomb", unc.coulomb, nv, "fraction")
        rel_v = band_values("viscous", unc.viscous, nv, "fraction")
        zeros = np.zeros(nv)
        if isinstance(friction, CoulombViscous):
            model, Fc, Fv = friction, np.abs(friction.Fc), np.abs(friction.Fv)
        elif friction is None:
            model, Fc, Fv = None, zeros, zeros
        elif (rel_c > 0).any() or (rel_v > 0).any() or unc.stiction:
            raise InvalidParameter("friction", friction.kind,
                                   "relative friction bands and stiction need a coulomb-viscous "
                                   "model; give absolute bands (coulomb_abs, viscous_abs) and "
                                   "stiction=False, or identify a coulomb-viscous model")
        else:
            model, Fc, Fv = None, zeros, zeros
        return cls(model, Fc, Fv,
                   rel_c * Fc + band_values("coulomb_abs", unc.coulomb_abs, nv, "N m"),
                   rel_v * Fv + band_values("viscous_abs", unc.viscous_abs, nv, "N m s/rad"),
                   band_values("offset", unc.offset, nv, "N m"), bool(unc.stiction),
                   float(unc.still_velocity))

    def errors(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-sample friction error bounds ``(sliding, stuck)`` shaped like ``v``, in N m."""
        s = np.abs(self.model.sign(v)) if self.model is not None else np.zeros_like(v)
        sliding = self.dFc * s + self.dFv * np.abs(v) + self.dF0
        if not self.stiction:
            return sliding, np.zeros_like(v)
        # stuck: the model compensates Fc s(v) (+ Fv v), the joint holds anything in +-(Fc + dFc);
        # moving: a smoothed sign (tanh) falls short of the full Fc a slipping joint feels by
        # Fc (1 - |s(v)|), which outgrows the Coulomb band below vs atanh(1 - dFc / Fc)
        stuck = np.where(np.abs(v) < self.still_velocity, self.Fc * s + self.Fc + self.dFc,
                         self.Fc * (1.0 - s))
        return sliding, stuck


def _positive_filter(b: np.ndarray, h: np.ndarray, K: np.ndarray, method: str) -> np.ndarray:
    """A bound of the observer's recursion driven by an input within ``+-b`` (trapezoid inputs).

    The exact recursion (and forward Euler with ``K h <= 1``) has a positive impulse response:
    the bound is the recursion of ``b`` itself. Forward Euler with ``1 < K h < 2`` alternates in
    sign; ``|r+| <= |1 - K h| |r| + K |dy|`` bounds it.
    """
    dy = trapezoid(b, h)
    if method != "euler" or not (np.outer(h, K) > 1).any():
        return filter_residual(dy, h, K, method)
    a = np.abs(1.0 - np.outer(h, K))
    out = np.zeros((len(b), b.shape[1]))
    for k in range(len(dy)):
        out[k + 1] = a[k] * out[k] + K * dy[k]
    return out


#: Clip of the robust spread (in its own standard deviations) of :func:`clipped_sigma`.
CLIP = 4.0
#: Share of a normal variance within +-CLIP sigma (the clipped variance's correction).
_CLIP_SHARE = 0.998866


def clipped_sigma(x: np.ndarray, iterations: int = 5) -> float:
    """Standard deviation of the bulk of ``x`` (1-D): the spread within ``CLIP`` of its own
    standard deviation about the median, started from the median absolute deviation and
    iterated. Blind to sparse large values (contact transients) like the MAD, but unbiased for
    noise that is not normal (a quantisation step, occasional counts) as long as its tails stay
    within the clip."""
    x = np.asarray(x, float)
    x = x - np.median(x)
    s = MAD_TO_SIGMA * float(np.median(np.abs(x)))
    if s == 0.0:
        s = float(np.sqrt(np.mean(x * x)))
    for _ in range(iterations):
        keep = np.abs(x) <= CLIP * s
        if not keep.any():
            break
        x = x - x[keep].mean()
        s_new = float(np.sqrt(np.mean(x[keep] ** 2) / _CLIP_SHARE))
        if abs(s_new - s) <= 1e-9 * s_new:
            return s_new
        s = s_new
    return s


#: Order of the differences of block means in :func:`innovation_noise`.
ORDER = 3


def _block_differences(c: np.ndarray, m: int, order: int) -> np.ndarray:
    """``order``-th differences of the overlapping means of ``m`` samples, from cumulative
    sums ``c`` (the sums' ``order + 1``-th differences at spacing ``m``)."""
    from math import comb

    n = len(c) - 1
    k = np.arange(n - (order + 1) * m + 1)
    out = np.zeros(len(k))
    for i in range(order + 2):
        out += (-1) ** (order + 1 - i) * comb(order + 1, i) * c[k + i * m]
    return out / m


def innovation_noise(e: np.ndarray, h: float, gain: float | np.ndarray, method: str = "exact"
                     ) -> np.ndarray:
    """Standard deviation (nv,) in N m of the residual's noise, from its innovations.

    ``e (N - 1, nv)`` is the per-interval torque mismatch the observer filters
    (``r+ = a r + (1 - a) e``, ``e = dy / h``), ``h`` the median sample step in s. Noise reaches
    ``e`` in two ways: torque noise (and a position's through ``g(q)``) as itself, white with
    variance ``A``; velocity noise (and a position's through ``M(q)``) as a difference,
    ``e = d+ - d`` with ``var d = B``, because ``p = M v`` enters as ``p+ - p``. Their residual
    variances are ``A (1 - a) / (1 + a)`` and ``2 B (1 - a)^2 / (1 + a)``. Third differences of
    means of ``m`` samples have variance ``20 A / m + 70 B / m^2`` (blind to quadratic trends:
    model error, contact): at ``m = 1.75 / (1 - a)`` that is the residual's variance times
    ``20 (1 + a) / 1.75`` for both kinds and any mix. It is read at the two whole block
    lengths around that ``m``, each by :func:`clipped_sigma` (robust to contact), and
    interpolated in ``1/m``. Noise correlated over more than ``m`` samples
    is not separated.

    Raises:
        InvalidParameter: Fewer than ``4 m + 20`` samples at the needed block length.
    """
    e = np.asarray(e, float)
    nv = e.shape[1]
    K = gains_vector(gain, nv)
    if method not in METHODS:
        raise InvalidParameter("method", method, f"use one of {', '.join(METHODS)}")
    a = np.exp(-K * h) if method == "exact" else 1.0 - K * h
    c = np.concatenate([np.zeros((1, nv)), np.cumsum(e, axis=0)])
    sigma = np.empty(nv)
    from math import comb

    P, Q = comb(2 * ORDER, ORDER), comb(2 * ORDER + 2, ORDER + 1)   # 20, 70 for ORDER 3
    for j in range(nv):
        cA = (1.0 - a[j]) / (1.0 + a[j])                 # residual variance per unit A
        m1 = max(1, int(np.floor(Q / P / (2.0 * (1.0 - a[j])))))
        m2 = m1 + 1
        if len(e) < (ORDER + 1) * m2 + 20:
            raise InvalidParameter("residual", e.shape, f"needs at least "
                                   f"{(ORDER + 1) * m2 + 21} samples "
                                   f"to measure its noise at gain {K[j]:g}; give a longer log "
                                   "or the noise levels instead")
        # read at m as if m were the right length: cA A + 3.5 cA B / m, linear in 1/m; the
        # residual's variance is its value at 1/m* (a convex mix of the two: no amplification)
        est = [clipped_sigma(_block_differences(c[:, j], m, ORDER)) ** 2 * cA * m / P
               for m in (m1, m2)]
        lam = (2.0 * (1.0 - a[j]) * P / Q - 1.0 / m2) / (1.0 / m1 - 1.0 / m2)
        sigma[j] = np.sqrt(max(lam * est[0] + (1.0 - lam) * est[1], 0.0))
    return sigma


def _variance_factors(gain: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Residual variance per unit white (``A``) and per unit differenced (``B``) innovation
    noise at gains ``gain`` (exact discretisation, step ``h``)."""
    a = np.exp(-np.asarray(gain, float) * h)
    return (1.0 - a) / (1.0 + a), 2.0 * (1.0 - a) ** 2 / (1.0 + a)


@dataclass
class InnovationNoise:
    """The two kinds of noise in the observer's innovations ``e = dy / h``, per joint.

    Attributes:
        white: Variance ``A`` (nv,) in N^2 m^2 of the part that is white (torque noise).
        differenced: Variance ``B`` (nv,) in N^2 m^2 of ``d`` in the part ``d+ - d``
            (velocity noise through ``p = M v``).
        dt: Sample step in s.
    """

    white: np.ndarray
    differenced: np.ndarray
    dt: float

    @classmethod
    def measure(cls, e: np.ndarray, h: float, gain: float) -> InnovationNoise:
        """``A`` and ``B`` from the residual's noise measured (:func:`innovation_noise`) at
        ``gain`` and at an eighth of it (or the lowest gain the samples allow), where the two
        kinds weigh differently (``A`` as ``K h``, ``B`` as ``(K h)^2``)."""
        e = np.asarray(e, float)
        k1 = float(gain)
        # the lowest gain whose block length the samples hold: m2 = 1.75 / (1 - a) + 1
        room = max((len(e) - 20) / 4.0 - 1.0, 1.75)
        k_low = -np.log(max(1.0 - 1.75 / room, 1e-12)) / h
        k2 = min(k1, max(k1 / 8.0, 1.001 * k_low))
        v1 = innovation_noise(e, h, k1) ** 2
        cA1, cB1 = _variance_factors(np.array([k1]), h)
        if k2 >= k1 * 0.999:              # too few samples for a second gain: all white
            return cls(v1 / cA1[0], np.zeros_like(v1), float(h))
        v2 = innovation_noise(e, h, k2) ** 2
        cA2, cB2 = _variance_factors(np.array([k2]), h)
        det = cA1[0] * cB2[0] - cA2[0] * cB1[0]
        A = (v1 * cB2[0] - v2 * cB1[0]) / det
        B = (cA1[0] * v2 - cA2[0] * v1) / det
        # the variances are positive: a negative part is none, the other one explains gain's
        A, B = np.where(B < 0, v1 / cA1[0], np.maximum(A, 0.0)), np.where(
            A < 0, v1 / cB1[0], np.maximum(B, 0.0))
        return cls(A, B, float(h))

    def sigma(self, gain: float | np.ndarray) -> np.ndarray:
        """The residual's noise (nv,) in N m at gains ``gain`` (one, or one per joint)."""
        cA, cB = _variance_factors(np.broadcast_to(np.asarray(gain, float),
                                                   self.white.shape), self.dt)
        return np.sqrt(cA * self.white + cB * self.differenced)


def noise_sigma(residual: np.ndarray, t: np.ndarray, gain: float | np.ndarray,
                method: str = "exact") -> np.ndarray:
    """Standard deviation (nv,) in N m of the residual's noise, robust to contact and slow model
    error, right for torque, velocity and position noise alike (docs/detection.md).

    The residual is inverted to the per-interval torque mismatch ``e_k`` it filters
    (``r_k+1 = a r_k + (1 - a) e_k``, ``method`` as the observer's), whose noise
    :func:`innovation_noise` measures and maps back through the filter.
    """
    r = np.asarray(residual, float)
    h = np.diff(np.asarray(t, float))
    K = gains_vector(gain, r.shape[1])
    if method not in METHODS:
        raise InvalidParameter("method", method, f"use one of {', '.join(METHODS)}")
    a = np.exp(-np.outer(h, K)) if method == "exact" else 1.0 - np.outer(h, K)
    e = (r[1:] - a * r[:-1]) / (1.0 - a)
    return innovation_noise(e, float(np.median(h)), K, method)


def thresholds(robot: Robot, log: JointLog, residual: np.ndarray, *,
               uncertainty: Uncertainty | None = None, gain: float | np.ndarray = 1000.0,
               friction: FrictionSpec = "robot", method: str = "exact",
               torque_hold: str = "zoh", noise: JointLog | np.ndarray | None = None,
               n_sigma: float = 4.0, payload_mass: float = 1.0) -> Thresholds:
    """Bounds of the contact-free residual along the motion of ``log``.

    Args:
        robot: The observer's model (the same one that produced ``residual``).
        log: The joint log the residual was computed on.
        residual: The observer's residual (N, nv) in N m.
        uncertainty: Parameter bands (default :class:`Uncertainty`()).
        gain: Observer gain K in 1/s used for the residual.
        friction: The friction the observer compensated (as :func:`estimate_residual`).
        method: Observer discretisation (``exact`` or ``euler``).
        torque_hold: ``zoh`` or ``linear``.
        noise: Where the noise level comes from: a contact-free :class:`JointLog` (the observer
            is run on it), per-joint residual standard deviations (nv,) in N m, or ``None`` to
            measure it on ``residual`` itself (robust to contact, see :func:`noise_sigma`).
        n_sigma: Noise margin in standard deviations.
        payload_mass: Point payload in kg for the mass parts of robots without a payload frame.

    Raises:
        InvalidParameter: A band, the gain, ``n_sigma`` or the residual's shape is unusable.
    """
    from forceobs.sensitivity import perturb
    from forceobs.sensitivity.superposition import part_responses

    log.validate(robot)
    unc = Uncertainty() if uncertainty is None else uncertainty
    nv = robot.nv
    K = gains_vector(gain, nv)
    if method not in METHODS:
        raise InvalidParameter("method", method, f"use one of {', '.join(METHODS)}")
    r = np.asarray(residual, float)
    if r.shape != (len(log), nv):
        raise InvalidParameter("residual", r.shape, f"needs shape ({len(log)}, {nv}) for this log")
    if not (np.isfinite(n_sigma) and n_sigma >= 0):
        raise InvalidParameter("n_sigma", n_sigma, "must be a finite number >= 0")
    fr = load_friction(friction, robot)
    h = np.diff(log.t)
    # the bounds are only valid for the residual of these settings: check it is that residual
    own = estimate_residual(robot, log, gain=K, friction=fr, method=method,
                            torque_hold=torque_hold)
    gap = float(np.abs(own - r).max())
    if gap > 1e-6 * max(1.0, float(np.abs(own).max())):
        raise InvalidParameter("residual", f"differs by {gap:.3g} N m",
                               "is not the observer's residual of this log with the given "
                               "gain, friction, method and torque_hold; pass the settings "
                               "it was computed with")

    sliding, stuck = FrictionBands.resolve(fr, nv, unc).errors(log.v)
    parts = {"friction": _positive_filter(sliding, h, K, method),
             "stiction": _positive_filter(stuck, h, K, method)}

    links = perturb.link_parts(robot, payload_mass)
    c_mass = band_values("mass", unc.mass, len(links), "fraction")
    mass = np.zeros_like(r)
    if (c_mass > 0).any():
        chosen = [p for p, c in zip(links, c_mass, strict=True) if c > 0]
        dr = part_responses(robot, log, chosen, K, method, torque_hold)
        mass = np.einsum("k,kni->ni", c_mass[c_mass > 0], np.abs(dr))
    if unc.payload > 0:
        dr = part_responses(robot, log, [perturb.payload_part(robot, payload_mass)], K, method,
                            torque_hold)
        mass = mass + unc.payload * np.abs(dr[0])
    parts["mass"] = mass

    arm = np.asarray(robot.model.armature, float)
    c_arm = band_values("armature", unc.armature, nv, "fraction") * arm
    armature = np.zeros_like(r)
    if (c_arm > 0).any():
        # rotor inertia enters only the momentum (p = I_a qd), on its own joint
        terms = MomentumTerms(log.v * c_arm, np.zeros_like(r))
        dy = momentum_increments(terms, log.t, log.v, np.zeros_like(r), None, torque_hold)
        armature = np.abs(filter_residual(dy, h, K, method))
    parts["armature"] = armature
    model = sum(parts.values(), np.zeros_like(r))

    if noise is None:
        sigma, source = noise_sigma(r, log.t, K, method), "residual"
    elif isinstance(noise, JointLog):
        free = estimate_residual(robot, noise, gain=K, friction=fr, method=method,
                                 torque_hold=torque_hold)
        sigma, source = noise_sigma(free, noise.t, K, method), "free-motion log"
    else:
        sigma, source = band_values("noise", noise, nv, "N m"), "given"
    margin = n_sigma * sigma
    settings = {"uncertainty": unc.to_dict(), "gain": K.tolist(), "method": method,
                "torque_hold": torque_hold, "n_sigma": float(n_sigma), "noise_source": source,
                "friction": None if fr is None else fr.to_dict()}
    return Thresholds(model + margin, model, parts, margin, sigma, log.t.copy(), settings)


def calibrate(robot: Robot, free: JointLog, *, uncertainty: Uncertainty | None = None,
              gain: float | np.ndarray = 1000.0, friction: FrictionSpec = "robot",
              method: str = "exact", torque_hold: str = "zoh", n_sigma: float = 4.0,
              min_samples: int = 2, margin: float = 1.1, max_factor: float = 50.0,
              payload_mass: float = 1.0) -> tuple[Uncertainty, float]:
    """Scale the bands until a contact-free log raises no alarm: ``(bands, factor)``.

    The shape of the uncertainty (which parameters, their relative sizes) comes from
    ``uncertainty``; one common factor is found by bisection as the smallest that keeps every
    sample of ``free`` inside its bounds (with ``min_samples`` debouncing), times ``margin``. The
    bound is affine in the factor (the stuck-joint ``Fc`` and the noise stay), so two threshold
    evaluations suffice. Factor 0 when the noise and stiction alone already explain ``free``.

    Raises:
        ForceobsError: Even ``max_factor`` times the bands leaves ``free`` outside its bounds
            (a contact in the "free" log, or a model error of another kind).
    """
    unc = Uncertainty() if uncertainty is None else uncertainty
    if not (np.isfinite(margin) and margin >= 1):
        raise InvalidParameter("margin", margin, "must be a number >= 1")
    if not (np.isfinite(max_factor) and max_factor > 0):
        raise InvalidParameter("max_factor", max_factor, "must be a number > 0")
    r = estimate_residual(robot, free, gain=gain, friction=friction, method=method,
                          torque_hold=torque_hold)

    def bounds(u: Uncertainty) -> Thresholds:
        return thresholds(robot, free, r, uncertainty=u, gain=gain, friction=friction,
                          method=method, torque_hold=torque_hold, n_sigma=n_sigma,
                          payload_mass=payload_mass, noise=None)

    th0 = bounds(unc.scaled(0.0))
    th1 = bounds(unc)
    slope = th1.bound - th0.bound

    def clean(f: float) -> bool:
        trial = Thresholds(th0.bound + f * slope, th0.model, th0.parts, th0.noise, th0.sigma,
                           th0.t)
        return not detect_in_residual(r, trial, min_samples=min_samples, merge=0.0).detected.any()

    if clean(0.0):
        return unc.scaled(0.0), 0.0
    if not clean(max_factor):
        raise ForceobsError(f"the contact-free log leaves its bounds even with the bands x "
                            f"{max_factor:g}; check that it has no contact, or widen the kinds "
                            "of uncertainty (e.g. the friction offset)")
    lo, hi = 0.0, float(max_factor)
    while hi - lo > 1e-3 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if clean(mid) else (mid, hi)
    factor = hi * margin
    return unc.scaled(factor), factor


def runs(flag: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and end (exclusive) indices of the runs of True in ``flag``."""
    d = np.diff(np.concatenate([[0], flag.astype(np.int8), [0]]))
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


def detect_in_residual(residual: np.ndarray, thresholds: Thresholds, *, min_samples: int = 2,
                       merge: float = 0.2) -> Detection:
    """Contact where any joint's residual leaves its bound.

    Args:
        residual: Residual (N, nv) in N m.
        thresholds: From :func:`thresholds` on the same log.
        min_samples: Consecutive samples outside the bounds before an alarm (debounce; the
            first of them is the onset).
        merge: Alarms separated by less than this many seconds are one event.

    Raises:
        InvalidParameter: Shapes do not match, or a setting is out of range.
    """
    r = np.asarray(residual, float)
    B = thresholds.bound
    if r.shape != B.shape:
        raise InvalidParameter("residual", r.shape, f"needs the thresholds' shape {B.shape}")
    if int(min_samples) != min_samples or min_samples < 1:
        raise InvalidParameter("min_samples", min_samples, "must be an integer >= 1")
    if not (np.isfinite(merge) and merge >= 0):
        raise InvalidParameter("merge", merge, "must be a finite time >= 0 s")
    t = thresholds.t
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(B > 0, np.abs(r) / B, np.where(np.abs(r) > 0, np.inf, 0.0))
    outside = np.asarray((ratio > 1.0).any(axis=1))
    start, end = runs(outside)
    keep = (end - start) >= min_samples
    start, end = start[keep], end[keep]
    if len(start) > 1:        # merge events closer than `merge`
        gap = t[start[1:]] - t[end[:-1] - 1]
        cut = np.flatnonzero(gap >= merge)
        start = start[np.concatenate([[0], cut + 1])]
        end = end[np.concatenate([cut, [len(end) - 1]])]
    detected = np.zeros(len(r), bool)
    for a, b in zip(start, end, strict=True):
        detected[a:b] = True
    joint = np.where(outside, np.argmax(ratio, axis=1), -1)
    return Detection(detected, start, end, ratio, joint, t, B)


@dataclass
class Score:
    """A detection against the true contact flag.

    Attributes:
        delays: Per true contact window, time in s from its start to the first alarm inside it
            (NaN when missed) (W,).
        releases: Per true contact window, time in s from its end to the end of the alarm
            event that detected it (the residual's decay through the observer's lag; NaN when
            missed) (W,).
        missed: Number of true contact windows without an alarm.
        false_events: Alarm events that overlap no true contact window.
        false_alarm_rate: Fraction of the contact-free samples inside false events (the decay
            of a detected contact after its window is in ``releases``, not here).
        windows: ``(start, end)`` in s of the true contact windows.
    """

    delays: np.ndarray
    releases: np.ndarray
    missed: int
    false_events: int
    false_alarm_rate: float
    windows: list[tuple[float, float]]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (NaN as ``None``)."""
        conv = lambda a: [None if not np.isfinite(d) else float(d) for d in a]  # noqa: E731
        return {"delays_s": conv(self.delays), "releases_s": conv(self.releases),
                "missed": self.missed, "false_events": self.false_events,
                "false_alarm_rate": self.false_alarm_rate, "windows_s": self.windows}


def score(detection: Detection, contact: np.ndarray) -> Score:
    """Delays, misses and false alarms of ``detection`` against the true ``contact`` (N,) flag.

    Raises:
        InvalidParameter: ``contact`` does not have one flag per sample.
    """
    truth = np.asarray(contact, bool)
    t = detection.t
    if truth.shape != detection.detected.shape:
        raise InvalidParameter("contact", truth.shape,
                               f"needs one flag per sample {detection.detected.shape}")
    ts, te = runs(truth)
    delays = np.full(len(ts), np.nan)
    releases = np.full(len(ts), np.nan)
    for i, (a, b) in enumerate(zip(ts, te, strict=True)):
        hit = np.flatnonzero(detection.detected[a:b])
        if hit.size:
            k = a + hit[0]
            delays[i] = t[k] - t[a]
            e = int(np.searchsorted(detection.onset, k, side="right")) - 1
            releases[i] = max(0.0, t[detection.end[e] - 1] - t[b - 1])
    false = np.zeros(len(truth), bool)
    n_false = 0
    for a, b in zip(detection.onset, detection.end, strict=True):
        if not truth[a:b].any():
            false[a:b] = True
            n_false += 1
    free = ~truth
    rate = float(false[free].mean()) if free.any() else 0.0
    windows = [(float(t[a]), float(t[b - 1])) for a, b in zip(ts, te, strict=True)]
    return Score(delays, releases, int(np.isnan(delays).sum()), n_false, rate, windows)
