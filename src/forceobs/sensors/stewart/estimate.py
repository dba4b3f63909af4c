"""Wrench on a pneumatic Stewart platform from its leg position errors (paper 003, eq. 6-10).

Leg forces ``f_leg = I_mp (L - alpha Lr)`` (eq. 6, 17), wrench ``w = J_c(h)^T f_leg`` at the
shell frame in world axes (eq. 8, ``method="full"``) or eq. (10) with the diagonal of ``J^T J``
(``method="diagonal"``). One implementation: :class:`StewartStream` is the estimator, and
:func:`estimate_stewart_wrench` runs it over a log. :func:`simulate_stewart` makes legs under an
applied wrench for it to work on. Conventions and numbers: docs/stewart.md.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from forceobs.errors import InvalidParameter, require_finite
from forceobs.model.spatial import change_reference
from forceobs.sensors.stewart.impedance import (
    LegImpedance,
    RationalImpedance,
    target_filter,
)
from forceobs.sensors.stewart.platform import SingularPose, StewartPlatform
from forceobs.sensors.stewart.pneumatic import LegParameters, PneumaticLegs

METHODS = ("full", "diagonal")

#: Default length in s of the unloaded stretch at the start of a log whose mean leg error is the
#: estimate's zero (``zero_time``).
ZERO_TIME = 0.25


def zero_samples(zero_time: float, dt: float) -> int:
    """Samples in the unloaded stretch: ``round(zero_time / dt)``, at least 1 (the first sample).

    Raises:
        InvalidParameter: ``zero_time`` is not a finite number >= 0.
    """
    try:
        z = float(zero_time)
    except (TypeError, ValueError):
        z = float("nan")
    if not (np.isfinite(z) and z >= 0):
        raise InvalidParameter("zero_time", zero_time, "give the length in s (>= 0) of the "
                               "unloaded stretch at the start of the log; 0 = the first sample")
    return max(1, int(round(z / dt)))


@dataclass(frozen=True)
class StewartRun:
    """A simulated run (ground truth and sensor signals).

    Attributes:
        t: Time, s, (N,).
        l: Measured piston displacements of legs a..f, m, (N, 6).
        l_ref: Reference displacements, m, (N, 6).
        pressure: Head-side pressure deviations, Pa, (N, 6).
        h: True pose, m and rad, (N, 6).
        wrench: Applied wrench at ``frame``, world axes (N, N m), (N, 6).
        leg_force: True loads along the legs (N, positive pulling out), (N, 6).
        frame: Frame the wrench is given at.
        settings: Parameters of the run.
    """

    t: np.ndarray
    l: np.ndarray
    l_ref: np.ndarray
    pressure: np.ndarray
    h: np.ndarray
    wrench: np.ndarray
    leg_force: np.ndarray
    frame: str
    settings: dict = field(default_factory=dict)


@dataclass(frozen=True)
class StewartEstimate:
    """Estimated wrench over time.

    Attributes:
        t: Time, s, (N,).
        wrench: Estimated applied wrench at ``frame``, world axes (N, N m), (N, 6).
        h: Pose from the measured legs, (N, 6).
        leg_force: Estimated leg loads, N, (N, 6).
        frame: Frame of the wrench (moment about its origin).
        method: ``"full"`` or ``"diagonal"``.
        reference: ``"local_world_aligned"``: world axes at the frame origin.
        rotation: World rotation of ``frame`` per sample, (N, 3, 3) (plate axes -> world).
    """

    t: np.ndarray
    wrench: np.ndarray
    h: np.ndarray
    leg_force: np.ndarray
    frame: str
    method: str
    reference: str = "local_world_aligned"
    rotation: np.ndarray | None = None

    @property
    def wrench_local(self) -> np.ndarray:
        """The wrench in the axes of ``frame`` (plate axes), moment about its origin, (N, 6)."""
        if self.rotation is None:
            raise InvalidParameter("rotation", None, "this estimate carries no frame rotations")
        # the frame's origin does not enter a change of axes at that origin
        return change_reference(self.wrench, self.rotation, np.zeros((len(self.wrench), 3)),
                                self.reference, "local")

    @property
    def force(self) -> np.ndarray:
        """Estimated force (eq. (11)), N, (N, 3)."""
        return self.wrench[:, :3]

    @property
    def magnitude(self) -> np.ndarray:
        """``|f|``, N, (N,)."""
        return np.linalg.norm(self.wrench[:, :3], axis=1)


def _frame(platform: StewartPlatform, frame: str | None) -> str:
    name = frame or platform.shell_frame or platform.platform_frame
    platform.robot.frame_id(name)
    return name


def estimate_stewart_wrench(platform: StewartPlatform, t: np.ndarray, l: np.ndarray,
                            l_ref: np.ndarray, *,
                            impedance: LegImpedance | RationalImpedance | None = None,
                            frame: str | None = None, method: str = "full",
                            omega_n: float = 8.0, zeta: float = 1.0, hold: str = "zoh",
                            zero_time: float = ZERO_TIME) -> StewartEstimate:
    """Applied wrench from the measured legs (eq. (6)-(10)).

    Args:
        t: Uniformly sampled time, s, (N,).
        l, l_ref: Measured and reference piston displacements, m, (N, 6) (``l_ref`` also (6,)).
        impedance: :class:`LegImpedance` (default eq. (17), K = 6.0e4 N/m, T1 = 0.13 s) or a
            :class:`~.impedance.RationalImpedance`.
        frame: Plate frame to give the wrench at (default: the shell frame).
        method: ``"full"`` (``J^T f_leg`` at the measured pose) or ``"diagonal"`` (eq. (10), the
            paper's diagonal of ``J^T J``).
        omega_n, zeta: Target response (eq. (4)), rad/s and damping ratio.
        hold: ``l_ref`` between samples: ``zoh`` (default), ``linear`` or ``tustin`` (the paper's;
            a moving reference then leaves a ghost force).
        zero_time: Unloaded stretch at the start, s (default 0.25): its mean leg error is the zero
            (0: the first sample; within it, the mean so far).

    Raises:
        InvalidParameter: Bad shapes, non-uniform time, unknown method, legs beyond the stroke,
            a log shorter than ``zero_time``.
        LogError: NaN in the signals.
        SingularPose, ConvergenceError: From the forward kinematics.
    """
    if method not in METHODS:
        raise InvalidParameter("method", method, f"use one of {', '.join(METHODS)}")
    t = np.asarray(t, float)
    l = np.asarray(l, float)
    if l.ndim != 2 or l.shape[1] != 6 or len(l) != len(t) or len(t) < 2:
        raise InvalidParameter("l", l.shape, f"must have shape ({len(t)}, 6), one row per time")
    l_ref = _reference(l_ref, l.shape)
    require_finite("l", l)
    require_finite("l_ref", l_ref)
    dt = float(np.mean(np.diff(t)))
    if not dt > 0 or np.max(np.abs(np.diff(t) - dt)) > 1e-6 * dt + 1e-12:
        raise InvalidParameter("t", "non-uniform", "the impedance filter needs uniform sampling")
    n0 = zero_samples(zero_time, dt)
    if n0 > len(t):
        raise InvalidParameter("zero_time", zero_time, f"is longer than the log ({len(t)} "
                               f"samples of {dt:.6g} s); give a shorter unloaded stretch")
    stream = StewartStream(platform, dt, impedance=impedance, frame=frame, method=method,
                           omega_n=omega_n, zeta=zeta, hold=hold, zero_time=zero_time)
    n = len(t)
    W, h, f_leg, rot = np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 3, 3))
    for k in range(n):                      # the batch is the stream run over the samples
        W[k], rot[k], h[k], f_leg[k] = stream.step(l[k], l_ref[k])
    return StewartEstimate(t, W, h, f_leg, stream.frame, method, rotation=rot)


def _reference(l_ref: object, shape: tuple[int, ...]) -> np.ndarray:
    """``l_ref`` as (N, 6): one reference (6,) for the whole log or one row per sample."""
    r = np.asarray(l_ref, float)
    if r.shape not in ((6,), (1, 6), shape):
        raise InvalidParameter("l_ref", r.shape, f"give the six leg references (6,) in m, or one "
                               f"row per sample {shape}")
    return np.broadcast_to(r, shape)


def _wrench(platform: StewartPlatform, h: np.ndarray, f_leg: np.ndarray, frame: str,
            method: str) -> tuple[np.ndarray, np.ndarray]:
    """Wrench at ``frame`` (world axes) and the frame's rotation at pose ``h``, one sample.

    Raises:
        SingularPose: The measured pose is singular (the legs do not determine the wrench).
    """
    pose = platform.at(h, frame)                        # one kinematics pass for all of it
    if not pose.measure >= platform.singular_tol:
        raise SingularPose(h, pose.measure, platform.singular_tol)
    Jc = pose.twist_jacobian
    if method == "full":
        w = Jc.T @ f_leg                                                    # eq. (8)
    else:
        w = np.diag(Jc.T @ Jc) * np.linalg.solve(Jc, f_leg)                # eq. (10), diag J^T J
    return w, pose.placement.rotation.copy()


@dataclass
class StewartSample:
    """One sample of :class:`StewartStream` (same quantities as :class:`StewartEstimate`).

    Attributes:
        wrench: Applied wrench at the frame, world axes (N, N m), (6,).
        wrench_local: The same in the frame's (plate) axes, (6,).
        h: Pose from the measured legs, (6,).
        leg_force: Estimated leg loads, N, (6,).
    """

    wrench: np.ndarray
    wrench_local: np.ndarray
    h: np.ndarray
    leg_force: np.ndarray


class _Recursion:
    """``scipy.signal.lfilter(b, a, x)`` one sample at a time (transposed direct form II)."""

    def __init__(self, b: np.ndarray, a: np.ndarray, n: int) -> None:
        b, a = np.ravel(b).astype(float), np.ravel(a).astype(float)
        m = max(len(a), len(b))
        self.b = np.pad(b, (0, m - len(b))) / a[0]
        self.a = np.pad(a, (0, m - len(a))) / a[0]
        self.z = np.zeros((m - 1, n))

    def step(self, x: np.ndarray) -> np.ndarray:
        b, a, z = self.b, self.a, self.z
        y = b[0] * x + (z[0] if len(z) else 0.0)
        for i in range(len(z)):
            z[i] = b[i + 1] * x - a[i + 1] * y + (z[i + 1] if i + 1 < len(z) else 0.0)
        return y


class StewartStream:
    """The estimator, one sample per :meth:`update` (:func:`estimate_stewart_wrench` runs it
    over a log).

    Args:
        dt: Sampling period of the legs, s.
        impedance, frame, method, omega_n, zeta, hold, zero_time: As
            :func:`estimate_stewart_wrench`.

    The first ``round(zero_time / dt)`` updates are the unloaded stretch: their mean leg error is
    the zero, each of them using the mean so far.
    """

    def __init__(self, platform: StewartPlatform, dt: float, *,
                 impedance: LegImpedance | RationalImpedance | None = None,
                 frame: str | None = None, method: str = "full", omega_n: float = 8.0,
                 zeta: float = 1.0, hold: str = "zoh", zero_time: float = ZERO_TIME) -> None:
        if method not in METHODS:
            raise InvalidParameter("method", method, f"use one of {', '.join(METHODS)}")
        if not (np.isfinite(dt) and dt > 0):
            raise InvalidParameter("dt", dt, "must be a positive sampling period in s")
        self.platform = platform
        self.dt = float(dt)
        self.impedance = impedance or LegImpedance()
        self.frame = _frame(platform, frame)
        self.method = method
        self.zero_samples = zero_samples(zero_time, self.dt)
        self._target = _Recursion(*target_filter(self.dt, omega_n, zeta, hold), 6)
        imp = self.impedance
        self._leg = None if isinstance(imp, LegImpedance) else _Recursion(*imp.filter(self.dt), 6)
        # its step response, for the zero of the unloaded stretch
        self._ones = None if isinstance(imp, LegImpedance) else _Recursion(*imp.filter(self.dt), 1)
        self.reset()

    def reset(self) -> None:
        """Start again (the next sample is the unloaded start)."""
        self._r0: np.ndarray | None = None
        self._k = 0                      # samples so far
        self._e_sum = np.zeros(6)        # sum of the leg errors of the unloaded stretch so far
        self._e0 = np.zeros(6)           # the unloaded zero, set at the stretch's last sample
        self._h: np.ndarray | None = None
        self._e_prev = np.zeros(6)
        self._integral = np.zeros(6)     # of e, raw inside the stretch, of e - e0 after it
        self._target.z[:] = 0.0
        for rec in (self._leg, self._ones):
            if rec is not None:
                rec.z[:] = 0.0

    def update(self, l: object, l_ref: object) -> StewartSample:
        """One sample: measured displacements ``l`` (6,) and references ``l_ref`` (6,), m."""
        lm = np.asarray(l, float)
        r = np.asarray(l_ref, float)
        for name, v in (("l", lm), ("l_ref", r)):
            if v.shape != (6,) or not np.isfinite(v).all():
                raise InvalidParameter(name, np.round(v, 6).tolist() if v.size <= 6 else v.shape,
                                       "give 6 finite leg displacements in m")
        w, R, h, f_leg = self.step(lm, r)
        local = change_reference(w, R, np.zeros(3), "local_world_aligned", "local")
        return StewartSample(w, local, h, f_leg)

    def step(self, lm: np.ndarray, r: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`update` on checked (6,) floats; returns the wrench (world axes), the frame's
        rotation, the pose and the leg forces (new arrays)."""
        if self._r0 is None:
            self._r0 = r.copy()
        h = self.platform.forward_kinematics(lm, self._h)
        self._h = h
        e = lm - (self._target.step(r - self._r0) + self._r0)              # L - alpha Lr
        k, n0 = self._k, self.zero_samples
        self._k += 1
        if k < n0:
            # the unloaded stretch: filter the raw error and subtract the mean so far times the
            # filter's step response (linear: the batch's F(e - e0) - (m_k - e0) F(1))
            self._e_sum += e
            m = self._e_sum / (k + 1)
            if self._leg is None:                                          # eq. (17), trapezoid
                if k:
                    self._integral = self._integral + 0.5 * (e + self._e_prev) * self.dt
                f_leg = self.impedance.K * (self.impedance.T1 * (e - m) + self._integral
                                            - m * k * self.dt)
                if k == n0 - 1:          # from here on integrate e - e0
                    self._integral = self._integral - m * k * self.dt
            else:
                assert self._ones is not None
                f_leg = self._leg.step(e) - m * self._ones.step(np.ones(1))
                if k == n0 - 1:          # the filter's state for the input e - e0
                    self._leg.z -= self._ones.z * m
            self._e_prev = e - m if k == n0 - 1 else e
            if k == n0 - 1:
                self._e0 = m
        else:
            e = e - self._e0
            if self._leg is None:
                self._integral = self._integral + 0.5 * (e + self._e_prev) * self.dt
                self._e_prev = e
                f_leg = self.impedance.K * (self.impedance.T1 * e + self._integral)
            else:
                f_leg = self._leg.step(e)
        w, R = _wrench(self.platform, h, f_leg, self.frame, self.method)
        return w, R, h.copy(), np.asarray(f_leg, float).copy()


def simulate_stewart(platform: StewartPlatform, t: np.ndarray, wrench: np.ndarray, *,
                     params: LegParameters | None = None, h_ref: np.ndarray | None = None,
                     frame: str | None = None) -> StewartRun:
    """Legs under an applied wrench, each leg position-controlled (eq. (1)-(5); massless plate).

    Args:
        t: Time, s, (N,), uniformly sampled at ``params.dt``.
        wrench: Applied wrench at ``frame`` (default shell frame), world axes, (N, 6), held.
        params: Leg parameters (default: :class:`LegParameters`, 2.5 ms sampling).
        h_ref: Pose the controllers hold (default: home).

    Raises:
        InvalidParameter: Bad shapes or sampling, or legs driven beyond the stroke.
        SingularPose: The pose is singular.
    """
    params = params or LegParameters()
    t = np.asarray(t, float)
    W = np.asarray(wrench, float)
    if W.shape != (len(t), 6):
        raise InvalidParameter("wrench", W.shape, f"must have shape ({len(t)}, 6)")
    require_finite("wrench", W)
    if len(t) > 1 and np.max(np.abs(np.diff(t) - params.dt)) > 1e-9:
        raise InvalidParameter("t", "sampling", f"must be sampled at params.dt = {params.dt} s")
    h_ref = np.zeros(6) if h_ref is None else np.asarray(h_ref, float)
    name = _frame(platform, frame)
    platform.check_singular(h_ref)
    l0 = platform.inverse_kinematics(h_ref)
    legs = PneumaticLegs(params, 6)
    n = len(t)
    L = np.empty((n, 6))
    P = np.empty((n, 6))
    H = np.empty((n, 6))
    F = np.empty((n, 6))
    h = h_ref.copy()
    for k in range(n):
        l_meas, p_meas = legs.measure()
        L[k], P[k] = l0 + l_meas, p_meas
        h = platform.forward_kinematics(l0 + legs.displacement, h)
        H[k] = h
        F[k] = platform.leg_forces_from_wrench(h, W[k], name, check=False)
        legs.step(np.zeros(6), F[k])
    settings = {"params": asdict(params), "h_ref": h_ref.tolist(), "frame": name,
                "robot": platform.robot.name}
    return StewartRun(t, L, np.broadcast_to(l0, (n, 6)).copy(), P, H, W.copy(), F, name, settings)
