"""The cylindrical pair's height adjustment in simulation (paper 000, sec. 6; the ground truth of
``forceobs pair demo``): the sleeve on ulna7 rises at 2.5 mm/s through null, single-point, line
and two-point contact (four edge springs), the F/T reading with the tool's acceleration and
sensor noise; ``closed_loop`` feeds the estimator's corrections back. docs/pair.md.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from forceobs.errors import InvalidParameter
from forceobs.model.kinematics import dls_step
from forceobs.sensors.pair.bands import PairBands
from forceobs.sensors.pair.estimator import SENSOR_RANGES, PairEstimator
from forceobs.sensors.pair.model import (
    STATES,
    PairGeometry,
    contact_frame,
    ft_reading,
    sensor_rotation,
)
from forceobs.sim.rigs.pair_rig import COM_FRAME, SENSOR_FRAME, load_stage, mount_tool

PHASES = ("null", "single", "line", "two_point")


@dataclass(frozen=True)
class PairScenario:
    """Settings of a simulated height adjustment (SI units; sec. numbers of the pair paper).

    Attributes:
        environment: ``static`` or ``dynamic`` (inner link on the moving stage).
        phase_duration: Seconds per contact phase (four phases).
        rate: F/T sample rate, Hz (500, sec. 6).
        speed: Height-adjustment speed, m/s (2.5 mm/s, sec. 6); negative lowers the sleeve.
        stiffness: Contact stiffness per edge spring, N/m.
        noise_force, noise_moment: Sensor noise (standard deviation), N and N m.
        stage_amplitude, stage_frequency: Stage motion (dynamic), m and Hz.
        alpha, beta: Contact-plane angle and sensor turn, rad (dynamic; static uses 0).
        gain_translation, gain_rotation: Closed loop: m/s per N of ``translation``, rad/s per N m
            of ``rotation``.
        sensor: F/T sensor ranges (:data:`.estimator.SENSOR_RANGES`, e.g. ``mini45``) or None:
            readings are clipped at its range and flagged.
    """

    environment: str = "static"
    phase_duration: float = 2.0
    rate: float = 500.0
    speed: float = 0.0025
    stiffness: float = 2.0e5
    noise_force: float = 0.1
    noise_moment: float = 0.005
    stage_amplitude: float = 0.01
    stage_frequency: float = 0.5
    alpha: float = 0.4
    beta: float = 0.2
    gain_translation: float = 2.5e-5
    gain_rotation: float = 4.0e-3
    seed: int = 0
    sensor: str | None = None

    def __post_init__(self) -> None:
        if self.environment not in ("static", "dynamic"):
            raise InvalidParameter("environment", self.environment, "use static or dynamic")
        for name in ("phase_duration", "rate", "stiffness"):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0:
                raise InvalidParameter(name, v, "must be > 0")
        if not np.isfinite(self.speed) or self.speed == 0:
            raise InvalidParameter("speed", self.speed, "give a non-zero speed in m/s (> 0 "
                                   "raises the sleeve, < 0 lowers it)")
        for name in ("noise_force", "noise_moment", "stage_amplitude", "stage_frequency",
                     "gain_translation", "gain_rotation"):
            v = getattr(self, name)
            if not np.isfinite(v) or v < 0:
                raise InvalidParameter(name, v, "must be >= 0")
        if int(self.seed) != self.seed or self.seed < 0:
            raise InvalidParameter("seed", self.seed, "give a whole number >= 0")
        if self.sensor is not None and self.sensor not in SENSOR_RANGES:
            raise InvalidParameter("sensor", self.sensor,
                                   f"use one of {', '.join(SENSOR_RANGES)} or None")


def script(geometry: PairGeometry, t: np.ndarray, phase_duration: float
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Scripted relative pose: phase index (N,), offset ``u`` (N,) in m, tilt (N,) in rad."""
    delta, tm = geometry.clearance, geometry.theta_max
    lt, lw = geometry.l_t, geometry.l_w
    th = np.array([0.0, 0.5 * tm, -0.1 * tm, -1.3 * tm])
    s = np.sin(th)
    u = np.array([
        0.0,
        delta + 0.0003 + lt * s[1],                 # A at the near edge: 60 N
        -delta - 0.00025 + (lt + lw) * s[2],        # B along the whole wall: line
        0.0,
    ])
    # two-point: A at the far edge and B at the near edge share the overlap 60/40
    overlap = -lw * s[3] - 2 * delta
    u[3] = delta + 0.6 * overlap + (lt + lw) * s[3]
    k = np.minimum((t // phase_duration).astype(int), 3)
    frac = t / phase_duration - k
    # fraction of a phase spent moving to the next pose: 0.3 s at most 30 % (a gentle move keeps
    # the tool's lateral inertia, which the static equations ignore, under the null band)
    ramp = min(0.3, 0.3 * phase_duration) / phase_duration
    w = np.clip(frac / ramp, 0.0, 1.0)
    w = 0.5 - 0.5 * np.cos(np.pi * w)
    prev = np.maximum(k - 1, 0)
    return k, u[prev] + w * (u[k] - u[prev]), th[prev] + w * (th[k] - th[prev])


def contact_forces(geometry: PairGeometry, u: float, theta: float, stiffness: float
                   ) -> tuple[float, float, float, float, str]:
    """Edge-spring contact: ``f_a, f_b`` (N), their depths (m) and the true state."""
    lt, lf, delta = geometry.l_t, geometry.l_t + geometry.l_w, geometry.clearance
    s = np.sin(theta)
    c_near, c_far = u - lt * s, u - lf * s
    a = (stiffness * max(c_near - delta, 0.0), stiffness * max(c_far - delta, 0.0))
    b = (stiffness * max(-delta - c_near, 0.0), stiffness * max(-delta - c_far, 0.0))
    f_a, f_b = a[0] + a[1], b[0] + b[1]
    d_a = (a[0] * lt + a[1] * lf) / f_a if f_a > 0 else lt
    d_b = (b[0] * lt + b[1] * lf) / f_b if f_b > 0 else lf
    tol = 0.5  # N: a spring carrying less than this is not counted as touching
    if f_a > tol and f_b > tol:
        state = "two_point"
    elif max(min(a), min(b)) > tol:
        state = "line"
    elif f_a > tol or f_b > tol:
        state = "single"
    else:
        state = "null"
    return f_a, f_b, d_a, d_b, state


def _stage_motion(sc: PairScenario, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if sc.environment == "static":
        z = np.zeros((len(t), 3))
        return z, z.copy(), z.copy()
    w = 2 * np.pi * sc.stage_frequency
    A = sc.stage_amplitude
    ph = np.array([0.0, np.pi / 2, 0.0])
    amp = np.array([A, 0.6 * A, 0.4 * A])
    om = np.array([w, w, 2 * w])
    x = amp * np.sin(om * t[:, None] + ph)
    v = amp * om * np.cos(om * t[:, None] + ph)
    a = -amp * om ** 2 * np.sin(om * t[:, None] + ph)
    return x - x[0], v, a


def _height(sc: PairScenario, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Height of the sleeve above its start (m) and its rate (m/s)."""
    t0 = 0.3  # s of smooth start (velocity ramps up)
    z = np.where(t < t0, sc.speed * (t - t0 / np.pi * np.sin(np.pi * t / t0)) / 2,
                 sc.speed * (t - t0 / 2))
    v = np.where(t < t0, sc.speed * (1 - np.cos(np.pi * t / t0)) / 2, sc.speed)
    return z, v


def simulate(scenario: PairScenario | None = None, geometry: PairGeometry | None = None, *,
             closed_loop: bool = False, bands: PairBands | None = None,
             progress: bool = False) -> dict[str, Any]:
    """Run one height adjustment; returns the time series (arrays of length N) and settings.

    Keys: ``t``, ``phase``, ``state`` (true), ``u``, ``theta``, ``f_a``, ``f_b`` (true, N),
    ``reading`` (N, 6), ``est_*`` (estimator outputs: state, d_value, f_a, f_b, sense, action,
    translation, rotation), ``platform_acc`` (N, 3), ``ee_z_acc`` (N,), ``sensor_rotation``
    (N, 3, 3) (from the arm model), ``tool_acc`` (N, 3), ``ee_z_vel`` (N,) the sleeve's axial
    velocity, ``settings``.
    """
    sc = scenario or PairScenario()
    geo = geometry or PairGeometry()
    dt = 1.0 / sc.rate
    t = np.arange(0.0, 4 * sc.phase_duration, dt)
    n = len(t)
    rng = np.random.default_rng(sc.seed)
    alpha, beta = (sc.alpha, sc.beta) if sc.environment == "dynamic" else (0.0, 0.0)
    phase, u_s, th_s = script(geo, t, sc.phase_duration)
    xs, vs, as_ = _stage_motion(sc, t)
    stage = load_stage()
    plat = stage.dynamics.frame_acceleration_batch(xs, vs, as_, "platform")[:, :3]
    from forceobs.model.kinematics import solve_ik
    from forceobs.model.robot import load_robot

    robot = mount_tool(load_robot("ulna7"))
    sensor, com = robot.frame_id(SENSOR_FRAME), robot.frame_id(COM_FRAME)
    q_guess = np.array([0.0, 0.5, 0.0, 1.5, 0.0, 1.14, 0.0])
    kin = robot.dynamics.at(q_guess)     # moved to each sample's q: one pass for pose and J
    p0 = kin.translation(sensor)
    n0 = contact_frame(np.array([alpha]))[0][0]
    q = solve_ik(robot, sensor, p0[None], sensor_rotation(th_s[0], alpha, beta)[0], q_guess)[0]
    z_h, v_h = _height(sc, t)
    direction = float(np.sign(sc.speed))
    est = PairEstimator(geo, bands, environment=sc.environment, alpha=alpha, beta=beta,
                        spin=0.0, ranges=sc.sensor)
    limit = None if sc.sensor is None else np.asarray(SENSOR_RANGES[sc.sensor], float)
    noise = np.hstack([rng.normal(0, sc.noise_force, (n, 3)),
                       rng.normal(0, sc.noise_moment, (n, 3))])
    keys = ("state", "d_value", "f_a", "f_b", "sense", "action", "translation", "rotation")
    out: dict[str, Any] = {f"est_{k}": [] for k in keys}
    rec = {k: np.zeros(n) for k in ("u", "theta", "f_a", "f_b", "ee_z_acc")}
    rec["ee_z_vel"] = v_h
    states, reading = [], np.zeros((n, 6))
    tool_acc = np.zeros((n, 3))
    rotations = np.zeros((n, 3, 3))
    du = dth = 0.0
    pivot = geo.l_t + geo.l_w / 2
    v_prev = np.zeros(robot.nv)
    gain = 50.0
    it = range(n)
    if progress:
        from tqdm import tqdm

        it = tqdm(it, desc=f"pair {sc.environment}{' closed' if closed_loop else ''}",
                  unit="sample", leave=False)
    for k in it:
        u, th = u_s[k] + du, th_s[k] + dth
        target = pin.SE3(sensor_rotation(th, alpha, beta)[0],
                         p0 + xs[k] + np.array([0.0, 0.0, z_h[k]]) + u * n0)
        kin.update(q, jacobians=True)
        M = kin.placement(sensor)
        e = pin.log6(M.actInv(target)).vector
        if not np.linalg.norm(e) < 0.05:           # also NaN: the arm no longer follows
            raise InvalidParameter("speed", sc.speed, f"the simulated arm does not follow the "
                                   f"sleeve at this speed (pose error {np.linalg.norm(e):.3g} at "
                                   f"t = {t[k]:.3f} s); give a slower one (the paper's: 0.0025 "
                                   "m/s)")
        J = kin.jacobian(sensor, "local")
        v = dls_step(J, gain * e, 1e-6)           # resolved-rate control of the sensor pose
        a = (v - v_prev) / dt if k else np.zeros(robot.nv)
        acc = robot.dynamics.frame_acceleration(q, v, a, com, "local_world_aligned")[:3]
        rot = M.rotation
        f_a, f_b, d_a, d_b, state = contact_forces(geo, u, th, sc.stiffness)
        w = ft_reading(geo, f_a, f_b, d_a, d_b, theta=th, alpha=alpha, beta=beta,
                       tool_acceleration=acc, motion=direction)[0] + noise[k]
        if limit is not None:
            w = np.clip(w, -limit, limit)             # a real sensor reads at most its range
        ee_z = acc[2] - plat[k, 2]
        s = est.update(w, platform_acc=plat[k], ee_z_acc=ee_z, sensor_rotation=rot,
                       ee_z_vel=v_h[k], motion=direction)
        if closed_loop:
            # rotate about the middle of the sleeve (a compliance centre), not the sensor origin
            step = sc.gain_rotation * s["rotation"] * dt
            du += sc.gain_translation * s["translation"] * dt + pivot * step
            dth += step
        for key in keys:
            out[f"est_{key}"].append(s[key])
        rec["u"][k], rec["theta"][k], rec["f_a"][k], rec["f_b"][k] = u, th, f_a, f_b
        rec["ee_z_acc"][k] = ee_z
        states.append(state)
        reading[k], tool_acc[k], rotations[k] = w, acc, rot
        q = pin.integrate(robot.model, q, v * dt)
        v_prev = v
    result: dict[str, Any] = {k: np.asarray(v) for k, v in out.items()}
    result.update(rec)
    result.update({"t": t, "phase": phase, "state": np.asarray(states), "reading": reading,
                   "platform_acc": plat, "tool_acc": tool_acc, "sensor_rotation": rotations,
                   "settings": {"scenario": asdict(sc), "geometry": geo.as_dict(),
                                "closed_loop": closed_loop, "robot": robot.name,
                                "bands": est.bands.as_dict()}})
    return result


def confusion(truth: np.ndarray, estimate: np.ndarray) -> tuple[np.ndarray, list[str], list[str]]:
    """Counts (4, 5): rows true states, columns estimated states plus ``ambiguous``."""
    rows = list(STATES)
    cols = rows + ["ambiguous"]
    mat = np.zeros((len(rows), len(cols)), dtype=int)
    for i, r in enumerate(rows):
        for j, c in enumerate(cols):
            mat[i, j] = int(np.sum((np.asarray(truth) == r) & (np.asarray(estimate) == c)))
    return mat, rows, cols
