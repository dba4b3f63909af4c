"""Samples of a running robot and the per-sample estimate, with the stream's counters.

:class:`LiveEstimator` takes joint samples in arrival order and gives the residual, the wrench
with its band, and the contact state per accepted sample; it counts what it does not accept
(repeated or late samples), the samples missing from the stamps' sequence (dropped on the wire or
in a full queue), and resets the observer over a gap longer than ``gap`` s.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from statistics import NormalDist

import numpy as np

from forceobs.errors import ForceobsWarning, InvalidParameter
from forceobs.model.joints import limited_coordinates
from forceobs.model.robot import Robot


@dataclass
class Sample:
    """One joint sample: stamp ``t`` in s, ``q`` (nq,), ``v``, ``tau`` (nv,) in the robot's
    joint order; ``received``: ``time.monotonic()`` at arrival, s; ``stamp``: the message's
    own stamp object when there is one (passed through to the outputs)."""

    t: float
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    received: float = 0.0
    stamp: object = None


class JointMatcher:
    """Puts a message's joints into the robot's order by name (any order, extra joints ignored).

    Args:
        robot: Its ``dof_names`` are the joints to find (1-DoF joints: nq == nv).
    """

    def __init__(self, robot: Robot) -> None:
        if robot.nq != robot.nv:
            raise InvalidParameter("--robot", robot.name, "has joints with nq != nv (free "
                                   "flyer, continuous): a JointState carries one position per "
                                   "joint; give a robot of revolute and prismatic joints")
        self.names = list(robot.dof_names)
        self._last: tuple[str, ...] | None = None
        self._index = np.arange(len(self.names))

    def order(self, names: Sequence[str]) -> np.ndarray | None:
        """Indices of the robot's joints in ``names``; ``None`` when one is missing."""
        key = tuple(names)
        if key != self._last:
            pos = {n: i for i, n in enumerate(key)}
            if any(n not in pos for n in self.names):
                return None
            self._index = np.array([pos[n] for n in self.names])
            self._last = key
        return self._index

    def missing(self, names: Sequence[str]) -> list[str]:
        """The robot's joints a message lacks."""
        return [n for n in self.names if n not in set(names)]


@dataclass
class Counters:
    """What the stream did: samples received, accepted, repeated (same stamp as the last one),
    late (older than the last one), dropped (lost before they reached the estimator, as the
    source counts them: DDS' lost and rejected samples), missing (the estimate from the
    stamps: the smaller of the samples held by steps longer than 1.5 nominal periods and the
    samples the nominal period puts between a run's first and last stamps minus those that
    came; it includes samples lost upstream, e.g. in the robot's driver), rejected (joints
    missing, not finite), gaps (longer than ``gap``) and resets."""

    received: int = 0
    accepted: int = 0
    repeated: int = 0
    late: int = 0
    dropped: int = 0
    missing: int = 0
    rejected: int = 0
    gaps: int = 0
    resets: int = 0

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


@dataclass
class Output:
    """The estimate at one accepted sample (docs/live.md).

    Attributes:
        t: The sample's stamp, s; ``stamp``: the message's own (passed through), or None.
        residual: Residual (nv,) in N m; ``q``: joint positions (nq,).
        wrench: ``[fx, fy, fz, mx, my, mz]`` in N, N m at the frame (NaN moments for ``force``).
        uncertainty: Half-width of ``wrench`` per axis (95 % of ``model_error`` plus, with
            detection, the worst case of a residual inside its bound).
        detected, onset, link, confidence: The detector's state (False, False, -1, 0 without).
        reset: The observer was reseeded at this sample (first sample or after a gap).
        delay: Processing end minus arrival, s.
        point: The localizer's latest point for this contact, m, world (NaN: none);
            ``point_t``: the stamp it was computed from (the localizer lags the input).
    """

    t: float
    residual: np.ndarray
    wrench: np.ndarray
    uncertainty: np.ndarray
    detected: bool = False
    onset: bool = False
    link: int = -1
    confidence: float = 0.0
    reset: bool = False
    delay: float = 0.0
    stamp: object = None
    q: np.ndarray | None = None
    point: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    point_t: float = math.nan


@dataclass
class Event:
    """A contact event: ``kind`` ``detected`` or ``released`` at ``t`` (s), or ``localized``
    (the localizer's answer for the sample at ``t``, at its own rate); the link name, the force
    (N: at the frame for ``detected``, at the point for ``localized``), the contact point (m,
    world; NaN but for ``localized``) and whether the link (the point) is ambiguous (isolation
    confidence below one half; the localizer's flag)."""

    kind: str
    t: float
    link: str = ""
    force: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    point: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    confidence: float = 0.0
    ambiguous: bool = False


class LiveEstimator:
    """Observer, wrench and (optionally) detector at the input rate, one sample at a time.

    Args:
        frame: Frame of the wrench (default: the tool frame).
        gain, friction, method, torque_hold: As :class:`MomentumObserver` (K in 1/s).
        reference: Axes and point of the wrench (``local_world_aligned``).
        components: ``wrench`` (6) or ``force`` (3; moments NaN).
        model_error: RMS model error per joint in N m for the band (None: none).
        detector: A :class:`~forceobs.observers.contact.ContactDetector` with the same gain and
            friction, or None.
        rate: Nominal input rate in Hz for the missing count (None: mean of the first 100 steps).
        gap: A stamp interval longer than this (s) resets (``on_gap="reset"``) or warns.
    """

    def __init__(self, robot: Robot, frame: str | None = None, *, gain=1000.0,
                 friction="robot", method: str = "exact", torque_hold: str = "zoh",
                 reference: str = "local_world_aligned", components: str = "wrench",
                 model_error: np.ndarray | None = None, detector=None,
                 rate: float | None = None, gap: float = 0.1, on_gap: str = "reset") -> None:
        from forceobs.observers.momentum import MomentumObserver
        from forceobs.observers.wrench import WrenchEstimator

        if not (math.isfinite(gap) and gap > 0):
            raise InvalidParameter("--gap", gap, "give a time > 0 s")
        if on_gap not in ("reset", "warn"):
            raise InvalidParameter("--on-gap", on_gap, "use reset or warn")
        if rate is not None and not (math.isfinite(rate) and rate > 0):
            raise InvalidParameter("--rate", rate, "give a rate > 0 Hz")
        self.robot = robot
        self.estimator = WrenchEstimator(robot, frame, components=components,
                                         reference=reference)
        self.frame = self.estimator.frame
        self.detector = detector
        self.observer = detector.observer if detector is not None else MomentumObserver(
            robot, gain, friction, method, torque_hold)
        self.model_error = None if model_error is None else np.asarray(model_error, float)
        # the wrench per sample: J from the robot's dynamics, (J J^T) w = J r
        est = self.estimator
        world_force = components == "force" and est.reference == "world"
        self._jac_ref = "local_world_aligned" if world_force else est.reference
        self._rows = est.width
        self._z = NormalDist().inv_cdf(0.975)
        from scipy.linalg.lapack import dposv

        self._posv = dposv
        self.period = None if rate is None else 1.0 / rate
        self._intervals: list[float] = []
        self.gap, self.on_gap = float(gap), on_gap
        self.counters = Counters()
        self._t: float | None = None
        self._t0, self._n, self._base, self._by_run, self._by_step = 0.0, 0, 0, 0, 0
        self._q: np.ndarray | None = None
        self._detected = False
        self.link_names = detector.names if detector is not None else []

    def reset(self) -> None:
        """Reseed the observer (and detector) at the next sample."""
        (self.detector if self.detector is not None else self.observer).reset()

    def warm(self) -> None:
        """Pay the first-call costs (numba kernels, Pinocchio and numpy set-up) before the
        first real sample: three samples at mid-range, then the state of a new estimator."""
        model = self.robot.model
        lo, hi = model.lowerPositionLimit, model.upperPositionLimit
        q = np.where(limited_coordinates(model), 0.5 * (lo + hi), 0.0)
        z = np.zeros(self.robot.nv)
        period = self.period
        for k in range(3):
            self.process(Sample(1e-3 * k, q, z, z))
        self.reset()
        self._t, self._detected, self._intervals = None, False, []
        self._t0, self._n, self._base, self._by_run, self._by_step = 0.0, 0, 0, 0, 0
        self.counters, self.period = Counters(), period

    def _wrench(self, q: np.ndarray, r: np.ndarray, bound: np.ndarray | None
                ) -> tuple[np.ndarray, np.ndarray]:
        """The wrench ``w = (J J^T)^-1 J r`` at the frame (the estimator's, without damping)
        and its half-width per axis: the worst case of a residual inside ``+- bound`` plus 95 %
        of the model error (independent joints), through ``P = (J J^T)^-1 J`` (the definition
        of :func:`~forceobs.observers.uncertainty.force_band`)."""
        J = self.robot.dynamics.frame_jacobian(q, self.estimator.frame_id, self._jac_ref)
        J = J[:self._rows]
        G = J @ J.T
        # Cholesky of the symmetric positive definite G straight through LAPACK (dposv): the
        # same solution as numpy.linalg.solve to rounding, without its ~20 us of checks
        need_p = bound is not None or self.model_error is not None
        rhs = np.column_stack([J @ r, J]) if need_p else (J @ r)[:, None]
        _, x, info = self._posv(G, rhs, lower=1, overwrite_a=1, overwrite_b=1)
        if info == 0:
            w, P = x[:, 0], x[:, 1:]
        else:                            # singular (info > 0): the estimator's pseudo-inverse
            w, P = self.estimator(q, r), np.linalg.pinv(J.T)
        band = np.zeros(self._rows)
        if need_p:
            if bound is not None:
                band += np.abs(P) @ bound
            if self.model_error is not None:
                band += self._z * np.sqrt((P ** 2) @ self.model_error ** 2)
        return w, band

    def process(self, s: Sample) -> tuple[Output | None, Event | None]:
        """Feed one sample in arrival order; ``(None, None)`` for one not accepted."""
        c = self.counters
        c.received += 1
        reset = self._t is None
        if self._t is not None:
            h = s.t - self._t
            if h == 0:
                c.repeated += 1
                return None, None
            if h < 0:
                c.late += 1
                return None, None
            if self.period is None:
                self._intervals.append(h)
                if len(self._intervals) >= 100:
                    self.period = float(np.mean(self._intervals))
            elif h > 1.5 * self.period:
                self._by_step += max(0, round(h / self.period) - 1)
            if h > self.gap:
                # the run so far and the gap's samples are settled; a new run starts here
                self._base = self._by_run + (round(h / self.period) - 1 if self.period else 0)
                self._t0, self._n = s.t, 0
                c.gaps += 1
                if self.on_gap == "reset":
                    self.reset()
                    c.resets += 1
                    reset = True
                else:
                    warnings.warn(f"a gap of {h * 1e3:.4g} ms in the joint stream at "
                                  f"t = {s.t:.6g} s: the observer carries its state over it "
                                  "(--on-gap warn)", ForceobsWarning, stacklevel=2)
        if not math.isfinite(float(s.q.sum()) + float(s.v.sum()) + float(s.tau.sum())):
            c.rejected += 1
            return None, None
        event = None
        bound = None
        if self.detector is not None:
            st = self.detector.update(s.t, s.q, s.v, s.tau)
            r, bound = st.residual, st.bound
            detected, onset, link, conf = st.detected, st.onset, st.link, st.confidence
        else:
            r = self.observer.update(s.t, s.q, s.v, s.tau)
            detected, onset, link, conf = False, False, -1, 0.0
        w, band = self._wrench(s.q, r, bound)
        if self._rows == 3:
            w = np.concatenate([w, np.full(3, np.nan)])
            band = np.concatenate([band, np.full(3, np.nan)])
        if onset or (detected and not self._detected):
            event = Event("detected", s.t, self.link_names[link] if link >= 0 else "",
                          w[:3].copy(), confidence=conf, ambiguous=conf < 0.5)
        elif self._detected and not detected:
            event = Event("released", s.t)
        self._detected = detected
        if self._t is None:
            self._t0, self._n, self._base = s.t, 0, self._by_run
        self._t = s.t
        self._n += 1
        if self.period is not None:
            # two estimates, each blind where the other sees: the steps longer than 1.5
            # periods (a bursty sender's late stamps count), and the samples the nominal clock
            # puts in this run minus those that came (bursts cancel; an uneven clock whose
            # mean step is not its median drifts); an absent sample is in both
            self._by_run = self._base + max(0, round((s.t - self._t0) / self.period) + 1
                                            - self._n)
            c.missing = min(self._by_step, self._by_run)
        c.accepted += 1
        out = Output(s.t, r, w, band, detected, onset, link, conf, reset,
                     time.monotonic() - s.received if s.received else 0.0, s.stamp, s.q)
        return out, event
