"""Point-surface contact detection for a compliant sensor at the flange (paper 002, sec. 4.1).

Eq. 17-27 for any sensor offset, TCP orientation and full compliance (the paper's eq. 25-27 are
``d_y = 0``, ``C`` diagonal, ``s_R_a = I``): zero TCP torque, and the rotation a pure TCP force
would cause. A Kalman filter tracks the surface orientation; ``delta`` in [0, 1] (1:
point-surface contact) combines both. docs/flange.md.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from forceobs.errors import InvalidParameter, finite_array
from forceobs.model.spatial import transform_wrench
from forceobs.sensors.flange.compliance import CompliantSensor
from forceobs.sensors.flange.pose import (
    ToolGeometry,
    as_pose,
    displaced_tcp,
    one_deflection,
    tcp_displacement,
)


def tcp_wrench(geometry: ToolGeometry, sensor_wrench: np.ndarray,
               deflection: np.ndarray | None = None, frame: str = "tool") -> np.ndarray:
    """Wrench at the TCP (TCP axes, moment about the TCP) from the sensor's, (6,) or (N, 6).

    Eq. (17)-(18) read backwards: ``f_t = f_s``, ``m_t = m_s - d x f_s`` (for ``s_R_a = I``),
    exact when the wrench refers to the tool-side flange ``s'`` (``frame="tool"``). For a
    calibration in the robot-side frame ``s`` (``frame="robot"``) pass the deflection (6,): the
    moment is then taken about the *displaced* TCP ``s_T_s'(xi) s_T_a`` (the undeflected lever
    would leave a false TCP torque of order ``|xi| |f|``, growing with the force squared).
    """
    w = finite_array("sensor_wrench", sensor_wrench)
    if frame not in ("robot", "tool"):
        raise InvalidParameter("frame", frame, "use robot or tool (the calibration's flange)")
    if frame == "tool":
        return transform_wrench(w, geometry.sensor_T_tcp.inverse())
    if deflection is None:
        raise InvalidParameter("deflection", None, "a robot-side calibration needs the "
                               "deflection to place the displaced TCP")
    sTa_ = CompliantSensor.pose(one_deflection(deflection)) * geometry.sensor_T_tcp
    return transform_wrench(w, sTa_.inverse())


def torque_noise(geometry: ToolGeometry, sensor: CompliantSensor, noise: np.ndarray
                 ) -> np.ndarray:
    """Covariance (3, 3) of the TCP torque, (N m)^2, from the deflection noise.

    Args:
        noise: Standard deviations of the measured deflection, (6,) ``[x, y, z, alpha, beta,
            gamma]`` in m and rad, or ``(translation, rotation)``.
    """
    sd = finite_array("noise", noise).reshape(-1)
    if sd.shape == (2,):
        sd = np.repeat(sd, 3)
    if sd.shape != (6,) or (sd < 0).any():
        raise InvalidParameter("noise", sd.tolist(), "give 6 (or translation, rotation) "
                               "standard deviations >= 0 in m and rad")
    G = (geometry.sensor_T_tcp.inverse().toDualActionMatrix() @ sensor.stiffness)[3:]
    return G @ np.diag(sd ** 2) @ G.T


def detector_thresholds(geometry: ToolGeometry, sensor: CompliantSensor, noise: np.ndarray, *,
                        coverage: float = 0.999, ratio: float = 4.0) -> dict[str, float]:
    """Torque floor and threshold of :class:`PointSurfaceDetector` from the sensor's noise.

    The floor is the ``coverage`` quantile of ``|m_t|`` under the noise alone (a chi distribution
    with 3 degrees of freedom on the largest standard deviation, a bound for any anisotropy):
    below it a torque is indistinguishable from zero. The threshold, above which the contact is
    a full one, is ``ratio`` times the floor (0.5 and 2 N m for the simulator's default noise).

    Returns:
        ``{"torque_floor": ..., "torque_threshold": ...}`` in N m, keyword arguments of the
        detector.
    """
    from scipy.stats import chi

    if not 0.5 < coverage < 1:
        raise InvalidParameter("coverage", coverage, "give a probability in (0.5, 1)")
    if not (np.isfinite(ratio) and ratio > 1):
        raise InvalidParameter("ratio", ratio, "the threshold must exceed the floor: ratio > 1")
    sigma = float(np.sqrt(max(np.linalg.eigvalsh(torque_noise(geometry, sensor, noise)).max(),
                              0.0)))
    floor = max(float(chi.ppf(coverage, 3)) * sigma, 1e-9)
    return {"torque_floor": floor, "torque_threshold": ratio * floor}


def pure_force_map(geometry: ToolGeometry, sensor: CompliantSensor) -> np.ndarray:
    """TCP displacement ``[a_p_a'; a_phi_a']`` per unit TCP force, (6, 3) in m/N and rad/N."""
    X = geometry.sensor_T_tcp.toDualActionMatrix()[:, :3]       # TCP force -> sensor wrench
    Ad = geometry.sensor_T_tcp.inverse().toActionMatrix()        # sensor twist -> TCP twist
    return Ad @ sensor.compliance @ X


def predicted_rotation(geometry: ToolGeometry, sensor: CompliantSensor,
                       tcp_translation: np.ndarray) -> np.ndarray:
    """Rotational deflection ``phi_0`` (rad, TCP axes) a pure TCP force would give (eq. 25-27).

    Args:
        tcp_translation: Measured ``a_p_a'`` in m, shape (3,) or (N, 3).

    Raises:
        InvalidParameter: The translational map is singular (no force explains the motion).
    """
    A = pure_force_map(geometry, sensor)
    Ap, Aphi = A[:3], A[3:]
    if np.linalg.cond(Ap) > 1e12:
        raise InvalidParameter("compliance", np.diag(sensor.compliance).tolist(),
                               "the TCP translation does not determine a TCP force; check the "
                               "translational compliance")
    G = Aphi @ np.linalg.inv(Ap)
    return finite_array("tcp_translation", tcp_translation) @ G.T


@dataclass
class SurfaceOrientationKF:
    """Kalman filter of the object (surface) orientation, a random walk in rotation-vector form.

    State: ``x = log3(R_n^T R_obj)`` (rad), the orientation relative to a nominal ``R_n``
    (world). Measurements: ``log3(R_n^T R_o)`` with ``R_o = T_a . a_T_o`` (eq. 10-13), weighted
    by the torque at the TCP (without torque the orientation is not measured, sec. 4.1).

    Attributes:
        nominal: ``R_n`` (3, 3), world.
        sigma0: Initial standard deviation in rad (large: contact begins at a single point).
        process: Random-walk density in rad^2/s.
        measurement: Standard deviation of one orientation measurement at ``torque_ref``, rad.
        torque_ref: TCP torque (N m) at which a measurement has its nominal weight.
        torque_min: Below this TCP torque (N m) no update is made.
    """

    nominal: np.ndarray = field(default_factory=lambda: np.eye(3))
    sigma0: float = 0.1
    process: float = 1e-6
    measurement: float = 2e-4
    torque_ref: float = 2.0
    torque_min: float = 1.0
    x: np.ndarray = field(default_factory=lambda: np.zeros(3))
    P: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name in ("sigma0", "measurement", "torque_ref", "torque_min"):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0:
                raise InvalidParameter(name, v, "must be a positive finite number")
        if not (np.isfinite(self.process) and self.process >= 0):
            raise InvalidParameter("process", self.process, "give a random-walk density >= 0 "
                                   "in rad^2/s (0: a fixed surface)")
        if self.P is None:
            self.P = np.eye(3) * self.sigma0**2

    @property
    def sigma(self) -> float:
        """Largest standard deviation of the estimate, rad."""
        assert self.P is not None
        return float(np.sqrt(np.linalg.eigvalsh(self.P).max()))

    @property
    def rotation(self) -> np.ndarray:
        """Estimated object orientation (3, 3), world."""
        return np.asarray(self.nominal) @ pin.exp3(self.x)

    def predict(self, dt: float) -> None:
        """Time update over ``dt`` s."""
        assert self.P is not None
        if not (np.isfinite(dt) and dt >= 0):
            raise InvalidParameter("dt", dt, "must be a finite time step >= 0 s")
        self.P = self.P + np.eye(3) * self.process * dt

    def update(self, object_rotation: np.ndarray, torque: float) -> bool:
        """Measurement update with the object orientation seen under a TCP torque (N m).

        Returns:
            Whether an update was made (``torque >= torque_min``).
        """
        if not np.isfinite(torque) or torque < self.torque_min:
            return False
        assert self.P is not None
        z = pin.log3(np.asarray(self.nominal).T @ np.asarray(object_rotation))
        r2 = self.measurement**2 * (self.torque_ref / torque) ** 2
        S = self.P + np.eye(3) * r2
        K = self.P @ np.linalg.inv(S)
        self.x = self.x + K @ (z - self.x)
        self.P = (np.eye(3) - K) @ self.P
        self.P = 0.5 * (self.P + self.P.T)
        return True

    def deviation(self, rotation: np.ndarray) -> float:
        """Angle (rad) between the estimated object orientation and ``rotation``."""
        return float(np.linalg.norm(pin.log3(self.rotation.T @ np.asarray(rotation))))


@dataclass
class Detection:
    """One sample of the point-surface detector (TCP axes unless said).

    Attributes:
        delta: 1 for point-surface contact, 0 for full contact or a real torque.
        torque: ``|m_t|`` at the TCP, N m.
        phi_measured: Measured rotational deflection ``a_phi_a'``, rad (3,).
        phi_predicted: ``phi_0`` of eq. (25)-(27), rad (3,).
        residual: ``|a_phi_a' - phi_0|``, rad.
        sigma: Kalman standard deviation of the object orientation, rad.
        deviation: Angle between estimated object and measured TCP orientation, rad.
        object_pose: ``T_o`` (eq. 10), world.
    """

    delta: float
    torque: float
    phi_measured: np.ndarray
    phi_predicted: np.ndarray
    residual: float
    sigma: float
    deviation: float
    object_pose: pin.SE3


class PointSurfaceDetector:
    """Sample-by-sample point-surface detection, giving the factor ``delta`` (paper 002 sec. 4.1).

    ``delta = d_torque * max(d_uncertain, d_deviation)`` with
    ``d_torque = clip((torque_threshold - |m_t|) / (torque_threshold - torque_floor))`` (1 below
    the noise floor, 0 above the threshold),
    ``d_uncertain = clip((sigma - sigma_certain) / (sigma_uncertain - sigma_certain))`` and
    ``d_deviation = clip(deviation / deviation_threshold)``.
    """

    def __init__(self, geometry: ToolGeometry, sensor: CompliantSensor, *,
                 torque_threshold: float = 2.0, torque_floor: float = 0.5,
                 sigma_certain: float = 1e-3,
                 sigma_uncertain: float = 5e-3, deviation_threshold: float = 5e-3,
                 method: str = "exact", kalman: SurfaceOrientationKF | None = None,
                 contact_force: float = 5.0) -> None:
        """Args:
            geometry: Sensor-to-TCP placement (from the URDF).
            torque_threshold, torque_floor: TCP torque (N m) above which the contact is full, below
                which it counts as zero (noise).
            sigma_certain, sigma_uncertain: Kalman sigma (rad) below which the surface orientation
                is known, above which it is unknown.
            deviation_threshold: TCP deviation (rad) from the estimated surface that is "big".
            method: ``exact`` (eq. 11) or ``twist`` (eq. 23-24) TCP displacement.
            kalman: Prior of the orientation filter (default :class:`SurfaceOrientationKF` with
                ``torque_min = torque_threshold``), copied; the running one is :attr:`kalman`.
            contact_force: TCP force (N) above which the tool touches; touching within
                ``deviation_threshold`` pauses the filter's random walk (the pad is held flush).

        Thresholds from the sensor's noise: :func:`detector_thresholds`.
        """
        for name, v in (("torque_threshold", torque_threshold), ("sigma_certain", sigma_certain),
                        ("deviation_threshold", deviation_threshold)):
            if not np.isfinite(v) or v <= 0:
                raise InvalidParameter(name, v, "must be a positive finite number")
        if not 0.0 <= torque_floor < torque_threshold:
            raise InvalidParameter("torque_floor", torque_floor,
                                   f"must lie in [0, torque_threshold={torque_threshold})")
        if not sigma_uncertain > sigma_certain:
            raise InvalidParameter("sigma_uncertain", sigma_uncertain,
                                   f"must exceed sigma_certain={sigma_certain}")
        if not (np.isfinite(contact_force) and contact_force >= 0):
            raise InvalidParameter("contact_force", contact_force, "give a force >= 0 in N")
        self.contact_force = float(contact_force)
        self.geometry = geometry
        self.sensor = sensor
        self.torque_threshold = float(torque_threshold)
        self.torque_floor = float(torque_floor)
        self.sigma_certain = float(sigma_certain)
        self.sigma_uncertain = float(sigma_uncertain)
        self.deviation_threshold = float(deviation_threshold)
        self.method = method
        self.kalman = (copy.deepcopy(kalman) if kalman is not None
                       else SurfaceOrientationKF(torque_min=torque_threshold))

    def step(self, tcp_pose: pin.SE3, deflection: np.ndarray, dt: float) -> Detection:
        """Process one measured deflection (6,) at the forward-kinematics TCP pose ``T_a``."""
        xi = one_deflection(deflection)
        tcp_pose = as_pose("tcp_pose", tcp_pose)
        w_t = tcp_wrench(self.geometry, self.sensor.wrench(xi), xi, self.sensor.frame)
        torque = float(np.linalg.norm(w_t[3:]))
        disp = tcp_displacement(self.geometry.sensor_T_tcp, xi, self.method)
        phi0 = predicted_rotation(self.geometry, self.sensor, disp[:3])
        residual = float(np.linalg.norm(disp[3:] - phi0))
        T_o = tcp_pose * displaced_tcp(self.geometry.sensor_T_tcp, xi, self.method)
        kf = self.kalman
        held = (np.linalg.norm(w_t[:3]) >= self.contact_force
                and kf.deviation(T_o.rotation) < self.deviation_threshold
                and kf.sigma < self.sigma_uncertain)
        kf.predict(0.0 if held else dt)      # a pad held flush keeps the surface's orientation
        kf.update(T_o.rotation, torque)
        sigma = kf.sigma
        deviation = kf.deviation(T_o.rotation)
        d_torque = np.clip((self.torque_threshold - torque)
                           / (self.torque_threshold - self.torque_floor), 0.0, 1.0)
        d_unc = np.clip((sigma - self.sigma_certain) / (self.sigma_uncertain - self.sigma_certain),
                        0.0, 1.0)
        d_dev = np.clip(deviation / self.deviation_threshold, 0.0, 1.0)
        delta = float(d_torque * max(d_unc, d_dev))
        return Detection(delta, torque, disp[3:].copy(), phi0, residual, sigma, deviation, T_o)


def detect_point_surface(geometry: ToolGeometry, sensor: CompliantSensor,
                         tcp_poses: list[pin.SE3], deflections: np.ndarray, t: np.ndarray, *,
                         torque_threshold: float = 2.0, torque_floor: float = 0.5,
                         sigma_certain: float = 1e-3, sigma_uncertain: float = 5e-3,
                         deviation_threshold: float = 5e-3, method: str = "exact",
                         kalman: SurfaceOrientationKF | None = None,
                         contact_force: float = 5.0) -> dict[str, np.ndarray]:
    """Run :class:`PointSurfaceDetector` over a recorded series.

    Args:
        tcp_poses: ``T_a`` per sample (forward kinematics, world).
        deflections: Measured deflections (N, 6), m and rad.
        t: Time (N,) in s.
        torque_threshold ... contact_force: The settings of :class:`PointSurfaceDetector`.

    Returns:
        Arrays ``delta``, ``torque``, ``residual``, ``sigma``, ``deviation`` (N,).
    """
    xi = finite_array("deflections", deflections)
    t = finite_array("t", t)
    if len(tcp_poses) != len(xi) or len(t) != len(xi):
        raise InvalidParameter("deflections", xi.shape,
                               f"needs one row per pose ({len(tcp_poses)}) and time ({len(t)})")
    if len(t) > 1 and not (np.diff(t) >= 0).all():
        row = int(np.argmax(np.diff(t) < 0)) + 1
        raise InvalidParameter("t", f"t[{row}] = {t[row]:g} s after {t[row - 1]:g} s",
                               "time must not decrease; sort the samples")
    det = PointSurfaceDetector(geometry, sensor, torque_threshold=torque_threshold,
                               torque_floor=torque_floor, sigma_certain=sigma_certain,
                               sigma_uncertain=sigma_uncertain,
                               deviation_threshold=deviation_threshold, method=method,
                               kalman=kalman, contact_force=contact_force)
    out = {k: np.empty(len(t)) for k in ("delta", "torque", "residual", "sigma", "deviation")}
    dts = np.diff(t, prepend=t[0])
    for i, (M, x) in enumerate(zip(tcp_poses, xi, strict=True)):
        d = det.step(M, x, float(dts[i]))
        for k in out:
            out[k][i] = getattr(d, k)
    return out
