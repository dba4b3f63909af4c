"""Contact detection with residual thresholds that know the model is wrong (docs/detection.md).

:func:`thresholds` bounds the contact-free residual sample by sample (inertial parts,
friction and stiction, noise); :func:`detect_in_residual` raises an alarm where a joint's
residual leaves its bound for ``min_samples`` samples, alarms closer than ``merge`` s merged.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from forceobs.checks import per_joint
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
)
from forceobs.observers.noise import noise_sigma, runs
from forceobs.observers.parts import link_parts, part_responses, payload_part
from forceobs.observers.residual import trapezoid

if TYPE_CHECKING:
    from forceobs.model.robot import Robot


@dataclass
class Uncertainty:
    """How wrong the observer's model may be: half-widths of the parameter bands.

    Relative bands are fractions (0.1 = +-10 %); absolute ones, in the parameter's unit, add to
    them. Scalars apply to every joint (or link).

    Attributes:
        coulomb, viscous, armature: ``Fc``, ``Fv`` and rotor-inertia bands, fractions.
        mass: Each link's spatial inertia, fraction (one value or one per joint body).
        payload: The payload's spatial inertia, fraction: a ``payload*`` frame's, else a point mass
            of ``payload_mass`` kg at the tool frame the model may miss.
        coulomb_abs, viscous_abs, offset: Absolute ``Fc`` (N m), ``Fv`` (N m s/rad), ``F0`` (N m).
        stiction: A joint slower than ``still_velocity`` (rad/s or m/s) may hold any friction in
            ``[-(Fc + dFc), Fc + dFc]``; a faster one feels the full ``Fc``.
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
        rel_c = per_joint("coulomb", unc.coulomb, nv, bound=">= 0", unit="fraction")
        rel_v = per_joint("viscous", unc.viscous, nv, bound=">= 0", unit="fraction")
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
        c_abs = per_joint("coulomb_abs", unc.coulomb_abs, nv, bound=">= 0", unit="N m")
        v_abs = per_joint("viscous_abs", unc.viscous_abs, nv, bound=">= 0", unit="N m s/rad")
        offset = per_joint("offset", unc.offset, nv, bound=">= 0", unit="N m")
        return cls(model, Fc, Fv, rel_c * Fc + c_abs, rel_v * Fv + v_abs, offset,
                   bool(unc.stiction), float(unc.still_velocity))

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
    """A bound of the observer's recursion driven by an input within ``+-b`` (trapezoid inputs):
    the recursion of ``b`` itself with ``|a|`` (:func:`~forceobs.observers.momentum.
    filter_residual` with ``bound=True``; ``a >= 0`` but for forward Euler with ``K h > 1``)."""
    return filter_residual(trapezoid(b, h), h, K, method, bound=True)


def thresholds(robot: Robot, log: JointLog, residual: np.ndarray, *,
               uncertainty: Uncertainty | None = None, gain: float | np.ndarray = 1000.0,
               friction: FrictionSpec = "robot", method: str = "exact",
               torque_hold: str = "zoh", noise: JointLog | np.ndarray | None = None,
               n_sigma: float = 4.0, payload_mass: float = 1.0) -> Thresholds:
    """Bounds of the contact-free residual along the motion of ``log`` (docs/detection.md).

    Args:
        robot, log, residual: The model, log and residual (N, nv) in N m it produced.
        gain, friction, method, torque_hold: As the observer used (K in 1/s).
        noise: A contact-free :class:`JointLog`, per-joint residual standard deviations (nv,)
            in N m, or ``None`` to measure it on ``residual`` (robust to contact).
        n_sigma: Noise margin in standard deviations.
        payload_mass: Point payload in kg for robots without a payload frame.

    Raises:
        InvalidParameter: A band, the gain, ``n_sigma`` or the residual's shape is unusable.
    """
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

    links = link_parts(robot, payload_mass)
    c_mass = per_joint("mass", unc.mass, len(links), bound=">= 0", unit="fraction")
    mass = np.zeros_like(r)
    if (c_mass > 0).any():
        chosen = [p for p, c in zip(links, c_mass, strict=True) if c > 0]
        dr = part_responses(robot, log, chosen, K, method, torque_hold)
        mass = np.einsum("k,kni->ni", c_mass[c_mass > 0], np.abs(dr))
    if unc.payload > 0:
        dr = part_responses(robot, log, [payload_part(robot, payload_mass)], K, method,
                            torque_hold)
        mass = mass + unc.payload * np.abs(dr[0])
    parts["mass"] = mass

    arm = np.asarray(robot.model.armature, float)
    c_arm = per_joint("armature", unc.armature, nv, bound=">= 0", unit="fraction") * arm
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
        sigma, source = per_joint("noise", noise, nv, bound=">= 0", unit="N m"), "given"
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
