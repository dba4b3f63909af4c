"""Paper 002's experiment in simulation: a heavy tool on a compliant sensor pressing a pin against
a surface (figs. 9-10) or into a hole (figs. 11-12), moved by a position-controlled robot with a
first-order lag towards the pose of eq. (7) (optionally revised by eq. (28)-(30)); the sensor's
deflection is the quasi-static equilibrium with the environment (``surface``, ``hole``,
``full``). Poses in m and rad at the TCP frame. docs/flange.md.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from scipy.optimize import root

from forceobs.errors import ConvergenceError, InvalidParameter, finite_array
from forceobs.model.kinematics import solve_pose
from forceobs.model.spatial import change_reference, transform_wrench
from forceobs.sensors.flange.compliance import CompliantSensor
from forceobs.sensors.flange.design import design_large_sensor
from forceobs.sensors.flange.detect import PointSurfaceDetector, detector_thresholds
from forceobs.sensors.flange.inhibit import inhibit_rotation, inhibit_translation
from forceobs.sensors.flange.pose import ToolGeometry, desired_offset, desired_pose, displaced_tcp

if TYPE_CHECKING:
    from forceobs.model.robot import Robot

SCENARIOS = ("surface", "hole", "full")
#: Compensation variants, as the curves of the paper's figs. 9-12.
VARIANTS = {
    "none": "without compensation",
    "rotation": "eq. (28), sec. 4.2",
    "translation": "eq. (28) + (29), sec. 4.3",
    "nominal": "eq. (30) + (29), sec. 4.4",
}


def default_robot() -> Robot:
    """The stand-alone tool on its ideal Cartesian carrier (``robots/flange_tool``)."""
    from forceobs.model.robot import load_robot
    from forceobs.model.sources import shipped_robots_dir

    return load_robot(shipped_robots_dir() / "flange_tool" / "flange_tool.urdf", tool_frame="tcp")


def default_sensor() -> CompliantSensor:
    """The large-scale sensor of sec. 5: 1200 N over +-2 mm, springs at r = 0.25 m."""
    return design_large_sensor(1200.0, 1200.0, 0.25).sensor()


@dataclass
class FlangeSimConfig:
    """Settings of one simulated run (SI units; equations of the flange paper, docs/flange.md).

    Attributes:
        scenario: ``surface``, ``hole`` or ``full``.
        force, torque: Desired ``f_td`` along the TCP z axis, N, and ``m_td`` (3,), N m.
        dt: Interface (control) period ``T_0``, s; ``robot_lag``: robot time constant, s.
        gap: Initial distance of the pin tip from the surface, m.
        env_stiffness, env_rot_stiffness: Contact stiffness, N/m, and of ``full``, N m/rad.
        backlash: Lateral play of the pin in the hole, m (``hole``).
        misalignment: Rotation vector of the object against the reference, rad (``full``).
        noise: Standard deviations of the measured deflection ``(translation m, rotation rad)``.
        bias: Bias of the measured deflection (6,), m and rad.
        phi_1, x_1: Bands of eq. (28)/(30), rad, and eq. (29), m.
        method: TCP displacement ``exact`` (eq. 11) or ``twist`` (eq. 23-24).
        offset: Compliance of the desired offset (eq. 5-6, :func:`~forceobs.sensors.flange.pose.
            desired_offset`): ``tcp_diagonal`` (default), ``paper`` (falls short on a long lever)
            or ``tcp``.
        detector: Keyword arguments of :class:`PointSurfaceDetector` (thresholds default to
            :func:`~.detect.detector_thresholds` of ``noise``).
    """

    scenario: str = "surface"
    force: float = 80.0
    torque: tuple[float, float, float] = (0.0, 0.0, 0.0)
    duration: float = 5.0
    dt: float = 0.012
    robot_lag: float = 0.2
    gap: float = 2e-4
    env_stiffness: float = 2e6
    env_rot_stiffness: float = 5e5
    backlash: float = 5e-4
    misalignment: tuple[float, float, float] = (0.0, 4e-3, 0.0)
    noise: tuple[float, float] = (2e-7, 5e-6)
    bias: tuple[float, ...] = (0.0,) * 6
    phi_1: float = 2e-3
    x_1: float = 2e-5
    method: str = "exact"
    offset: str = "tcp_diagonal"
    detector: dict[str, Any] = field(default_factory=dict)
    seed: int = 0

    def check(self) -> None:
        """Raise :class:`InvalidParameter` for a value that cannot be simulated."""
        if self.scenario not in SCENARIOS:
            raise InvalidParameter("scenario", self.scenario, f"use one of {', '.join(SCENARIOS)}")
        for name in ("duration", "dt", "robot_lag", "env_stiffness", "env_rot_stiffness",
                     "backlash", "phi_1", "x_1"):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0:
                raise InvalidParameter(name, v, "must be a positive finite number")
        if not np.isfinite(self.force) or self.force <= 0:
            raise InvalidParameter("force", self.force, "press with a positive force in N")
        for name, size in (("torque", 3), ("misalignment", 3), ("noise", 2), ("bias", 6)):
            v = finite_array(name, getattr(self, name))
            if v.size != size:
                raise InvalidParameter(name, getattr(self, name), f"give {size} numbers")
        if (np.asarray(self.noise, float) < 0).any():
            raise InvalidParameter("noise", self.noise, "give standard deviations >= 0 (m, rad)")
        if not np.isfinite(self.gap):
            raise InvalidParameter("gap", self.gap, "give a finite distance in m")
        if self.dt * 10 > self.duration:
            raise InvalidParameter("duration", self.duration,
                                   f"needs at least 10 steps of {self.dt} s")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) \
                or not 0 <= self.seed < 2 ** 63:
            raise InvalidParameter("seed", self.seed, "a seed is a whole number >= 0")
        from forceobs.limits import samples

        # a run keeps about 40 values per step (poses, forces, sensor readings, errors)
        samples("duration", self.duration, self.duration, self.dt, 40,
                "shorten the run (5 s)")


@dataclass
class FlangeRun:
    """Time series of one run (world axes; angles are rotation vectors against ``R_r``).

    Attributes:
        t: Time, s (N,).
        desired_position, desired_rotation: ``p_d - p_r``, m, and ``log3(R_r^T R_d)``, rad
            (N, 3); rotation component 1 is beta.
        real_position, real_rotation: The same of the real (displaced) TCP, m and rad (N, 3).
        delta: Point-surface factor (N,).
        force: Contact force on the tool at the TCP, N (N, 3).
        torque: ``|m_t|`` from the measured deflection, N m (N,).
        deflection: Measured sensor deflection (N, 6), m and rad.
        variant: Compensation variant (key of :data:`VARIANTS`).
    """

    t: np.ndarray
    desired_position: np.ndarray
    desired_rotation: np.ndarray
    real_position: np.ndarray
    real_rotation: np.ndarray
    delta: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    contact: np.ndarray
    deflection: np.ndarray
    scenario: str
    variant: str

    def settle_index(self, settle: float = 0.5) -> int:
        """First sample ``settle`` s after the first contact (end of the run if none)."""
        on = np.flatnonzero(self.contact)
        if on.size == 0:
            return len(self.t) - 1
        return int(min(np.searchsorted(self.t, self.t[on[0]] + settle), len(self.t) - 1))

    def drift(self, settle: float = 0.5) -> dict[str, float]:
        """Final drift of the desired pose after contact settled: ``x`` (m) and ``beta`` (rad)."""
        i = self.settle_index(settle)
        return {"x": float(self.desired_position[-1, 0] - self.desired_position[i, 0]),
                "beta": float(self.desired_rotation[-1, 1] - self.desired_rotation[i, 1]),
                "real_beta": float(self.real_rotation[-1, 1])}


class _Environment:
    """Contact wrench on the tool at the real TCP, world axes at the TCP (N, N m)."""

    def __init__(self, cfg: FlangeSimConfig, T_r: pin.SE3) -> None:
        self.cfg = cfg
        self.n = T_r.rotation[:, 2].copy()                # pressing direction (TCP z)
        self.p_s = T_r.translation + cfg.gap * self.n     # a point of the surface
        self.center = self.p_s.copy()                     # hole axis / contact point
        self.R_c = T_r.rotation @ pin.exp3(np.asarray(cfg.misalignment, float))

    def penetration(self, p: np.ndarray) -> float:
        return float(self.n @ (p - self.p_s))

    def wrench(self, M: pin.SE3) -> np.ndarray:
        cfg, p = self.cfg, M.translation
        pen = self.penetration(p)
        w = np.zeros(6)
        e = p - self.center
        e_lat = e - (self.n @ e) * self.n
        if cfg.scenario == "full":
            # the pin sits in a tight, misaligned bore from the start: lateral and rotational
            # springs always act, the bottom of the bore only under pressure
            w[:3] -= cfg.env_stiffness * e_lat
            w[3:] = -cfg.env_rot_stiffness * (self.R_c @ pin.log3(self.R_c.T @ M.rotation))
        if pen <= 0.0:
            return w
        w[:3] -= cfg.env_stiffness * pen * self.n
        if cfg.scenario == "hole":
            r = np.linalg.norm(e_lat)
            if r > cfg.backlash:
                w[:3] -= cfg.env_stiffness * (r - cfg.backlash) * e_lat / r
        return w


def _equilibrium(residual: Any, x0: np.ndarray) -> np.ndarray:
    """Root of the quasi-static sensor equilibrium, from the last deflection, then from rest."""
    best = None
    for start in (x0, np.zeros(6)):
        for method in ("hybr", "lm"):
            sol = root(residual, start, method=method, options={"xtol": 1e-13})
            err = float(np.linalg.norm(residual(sol.x)))
            if err < 1e-7:
                return sol.x
            if best is None or err < best[0]:
                best = (err, sol)
    assert best is not None
    raise ConvergenceError("sensor equilibrium", best[0], int(best[1].nfev),
                           "lower env_stiffness or the force")


def simulate_flange(config: FlangeSimConfig | None = None, variant: str = "none", *,
                    robot: Robot | None = None, sensor: CompliantSensor | None = None,
                    sensor_frame: str = "ft_sensor", tcp_frame: str = "tcp") -> FlangeRun:
    """Simulate one run of the pressing experiment.

    Args:
        config: Settings (default :class:`FlangeSimConfig`).
        variant: Key of :data:`VARIANTS`.
        robot: Robot carrying the tool (default :func:`default_robot`).
        sensor: The compliant sensor (default :func:`default_sensor`).
        sensor_frame: Sensor frame of the URDF.
        tcp_frame: TCP frame of the URDF.

    Raises:
        InvalidParameter: Unknown variant or scenario, bad settings.
        ConvergenceError: The equilibrium or the IK did not converge.
    """
    cfg = config or FlangeSimConfig()
    cfg.check()
    if variant not in VARIANTS:
        raise InvalidParameter("variant", variant, f"use one of {', '.join(VARIANTS)}")
    robot = robot or default_robot()
    sensor = sensor or default_sensor()
    geom = ToolGeometry.from_robot(robot, sensor_frame, tcp_frame)
    sTa = geom.sensor_T_tcp
    fs, fa = robot.frame_id(sensor_frame), robot.frame_id(tcp_frame)
    rng = np.random.default_rng(cfg.seed)

    q = robot.neutral()
    kin = robot.dynamics.at(q)      # one kinematics pass per step serves the sensor and the TCP
    T_r = kin.placement(fa)
    env = _Environment(cfg, T_r)
    w_td = np.concatenate([[0.0, 0.0, cfg.force], np.asarray(cfg.torque, float)])
    oTd = desired_offset(sensor, w_td, geom, cfg.offset)
    # torque floor / threshold from the measurement noise unless given (detector_thresholds)
    opts = {**detector_thresholds(geom, sensor, np.asarray(cfg.noise, float)), **cfg.detector}
    detector = PointSurfaceDetector(geom, sensor, method=cfg.method, **opts)
    kappa = 1.0 - np.exp(-cfg.dt / cfg.robot_lag)
    noise = np.array([cfg.noise[0]] * 3 + [cfg.noise[1]] * 3)
    bias = np.asarray(cfg.bias, float).reshape(6)
    C = sensor.compliance

    n = int(round(cfg.duration / cfg.dt)) + 1
    out = {k: np.zeros((n, 3)) for k in ("pd", "rd", "pr", "rr", "f")}
    delta, torque = np.zeros(n), np.zeros(n)
    contact = np.zeros(n, bool)
    defl = np.zeros((n, 6))
    xi = np.zeros(6)

    for k in range(n):
        kin.update(q)
        oMs, T_a = kin.placement(fs), kin.placement(fa)

        def residual(x: np.ndarray, oMs: pin.SE3 = oMs) -> np.ndarray:
            # the calibration's flange: robot side s (lever of the displaced TCP) or tool side
            sTa_real = CompliantSensor.pose(x) * sTa
            real = oMs * sTa_real
            w_local = change_reference(env.wrench(real), real.rotation, real.translation,
                                       "local_world_aligned", "local")
            w_s = transform_wrench(w_local, sTa_real if sensor.frame == "robot" else sTa)
            return (x - C @ w_s) / np.diag(C) ** 0.5

        xi = _equilibrium(residual, xi)
        real = oMs * CompliantSensor.pose(xi) * sTa
        xi_m = xi + bias + noise * rng.standard_normal(6)

        det = detector.step(T_a, xi_m, cfg.dt)
        T_o = T_a * displaced_tcp(sTa, xi_m, cfg.method)            # eq. (10)-(11)
        T_d = desired_pose(T_o, oTd)                                 # eq. (7)
        R_d, p_d = T_d.rotation, T_d.translation
        if variant != "none":
            R_d = inhibit_rotation(R_d, T_r.rotation, det.delta, det.phi_measured,
                                   det.phi_predicted, cfg.phi_1, nominal=variant == "nominal",
                                   tcp_rotation=T_a.rotation)
        if variant in ("translation", "nominal"):
            p_d = inhibit_translation(p_d, T_r.translation, T_r.rotation, det.delta,
                                      xi_m[:2], cfg.x_1)
        T_d = pin.SE3(R_d, p_d)

        out["pd"][k] = T_r.rotation.T @ (p_d - T_r.translation)
        out["rd"][k] = pin.log3(T_r.rotation.T @ R_d)
        out["pr"][k] = T_r.rotation.T @ (real.translation - T_r.translation)
        out["rr"][k] = pin.log3(T_r.rotation.T @ real.rotation)
        out["f"][k] = env.wrench(real)[:3]
        delta[k], torque[k] = det.delta, det.torque
        contact[k] = env.penetration(real.translation) > 0.0 or cfg.scenario == "full"
        defl[k] = xi_m

        T_cmd = T_a * pin.exp6(kappa * pin.log6(T_a.actInv(T_d)))
        q = solve_pose(robot, fa, T_cmd, q)

    t = np.arange(n) * cfg.dt
    return FlangeRun(t, out["pd"], out["rd"], out["pr"], out["rr"], delta, out["f"], torque,
                     contact, defl, cfg.scenario, variant)


def run_experiment(config: FlangeSimConfig | None = None,
                   scenarios: tuple[str, ...] = ("surface", "hole"),
                   variants: tuple[str, ...] = tuple(VARIANTS), *, robot: Robot | None = None,
                   sensor: CompliantSensor | None = None, progress: bool = False
                   ) -> dict[tuple[str, str], FlangeRun]:
    """All scenario x variant runs of the paper's figs. 9-12 (same noise seed in each)."""
    base = config or FlangeSimConfig()
    robot = robot or default_robot()
    sensor = sensor or default_sensor()
    jobs = [(s, v) for s in scenarios for v in variants]
    it = jobs
    if progress:
        from tqdm import tqdm

        it = tqdm(jobs, desc="flange runs", unit="run", file=__import__("sys").stderr)
    runs = {}
    for s, v in it:
        runs[(s, v)] = simulate_flange(replace(base, scenario=s), v, robot=robot, sensor=sensor)
    return runs


def drift_table(runs: dict[tuple[str, str], FlangeRun]) -> list[dict[str, Any]]:
    """Rows ``scenario, variant, x_mm, beta_mrad, x_ratio, beta_ratio, real_beta_mrad``.

    Ratios are the run's final drift over the uncompensated run of the same scenario.
    """
    rows = []
    for (s, v), run in runs.items():
        d = run.drift()
        ref = runs.get((s, "none"))
        r = ref.drift() if ref is not None else None
        rows.append({"scenario": s, "variant": v, "x_mm": d["x"] * 1e3,
                     "beta_mrad": d["beta"] * 1e3, "real_beta_mrad": d["real_beta"] * 1e3,
                     "x_ratio": abs(d["x"] / r["x"]) if r and r["x"] else float("nan"),
                     "beta_ratio": abs(d["beta"] / r["beta"]) if r and r["beta"] else float("nan")})
    return rows


def config_dict(cfg: FlangeSimConfig) -> dict[str, Any]:
    """JSON-serialisable settings."""
    return asdict(cfg)
