"""Run a simulation: reference, control at the control rate, plant at the (finer) step, log.

``simulate(robot, "wipe1")`` plans the wiping task's joint reference once (IK at knots, spline at
the control rate), then for every control instant ``t_k`` measures the state, computes the
computed-torque command, holds it (zero-order hold) over ``control_dt / dt`` plant steps, and
logs ``t_k, q_k, v_k, tau_k`` with the ground truth at ``t_k`` (contact wrench, ``tau_ext``,
contact flag, task phase).
"""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from forceobs.errors import InvalidParameter
from forceobs.friction.presets import load_friction
from forceobs.io.log import JointLog
from forceobs.model.robot import ROBOTS
from forceobs.sim.contact import Table
from forceobs.sim.control import ComputedTorque
from forceobs.sim.ik import plan_reference
from forceobs.sim.integrate import INTEGRATORS, Plant
from forceobs.sim.noise import Noise, parse_noise
from forceobs.sim.push import PushLoad, parse_pushes
from forceobs.sim.trajectory import PHASES, Reference, WipingTask, builtin_task

if TYPE_CHECKING:
    from forceobs.model.robot import Robot


@dataclass
class SimResult:
    """A simulation's log plus extras that do not fit a :class:`~forceobs.JointLog`.

    Attributes:
        log: The joint log (control rate).
        reference: The joint reference the controller tracked.
        ideal_residual: ``{K: r (N, nv)}``: the true ``tau_ext`` through the ideal first-order
            filter ``r' = K (tau_ext - r)``, integrated exactly at the plant step (``tau_ext``
            held over each step) and sampled at the log times.
        stick_steps: Plant steps that needed the stick/slip friction solve.
        friction_impulse: With ``record_friction=True``: the integral of the true joint friction
            torque over each log interval ``[t_k, t_k+1)`` in N m s, shape (N, nv) (last row 0).
    """

    log: JointLog
    reference: Reference
    ideal_residual: dict[float, np.ndarray] = field(default_factory=dict)
    stick_steps: int = 0
    friction_impulse: np.ndarray | None = None


def default_table(robot: Robot, frame: str | int | None = None) -> Table:
    """The table of ``robot``'s set-up: built-in (ulna7, panda) or placed automatically."""
    from forceobs.sim.setup import robot_setup

    setup = robot_setup(robot, frame)
    return Table(origin=np.array(setup.table_origin, float),
                 rotation=pin.rpy.rpyToMatrix(0.0, 0.0, setup.table_yaw), size=setup.table_size)


def _robot_id(robot: Robot) -> str:
    """What a log's settings name its robot by: the registry name, else its description file or
    URDF (so that ``forceobs view`` and ``observe`` load the same robot)."""
    desc = getattr(robot, "description", None)
    if robot.name in ROBOTS and ROBOTS[robot.name] is desc:
        return robot.name
    if desc is not None and desc.path is not None:
        return str(desc.path)
    return robot.name if robot.urdf_path is None else str(robot.urdf_path)


def _robot_extras(robot: Robot) -> dict[str, Any]:
    """Locks and rotor inertias given at load time on top of the robot's description, so that
    ``forceobs view`` rebuilds the same model from the log (``robot_locked``,
    ``robot_armature``)."""
    desc = getattr(robot, "description", None)
    own_locks = desc.locked if desc is not None else {}
    locked = {k: (0.0 if v is None else float(v))
              for k, v in getattr(robot, "locked_values", {}).items() if k not in own_locks}
    out: dict[str, Any] = {}
    if locked:
        out["robot_locked"] = locked
    return out


def check_steps(dt: float, control_dt: float) -> int:
    for name, val in (("dt", dt), ("control_dt", control_dt)):
        if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
            raise InvalidParameter(name, val, "must be a step > 0 s, e.g. 1e-4")
    ratio = control_dt / dt
    sub = int(round(ratio))
    if sub < 1 or abs(ratio - sub) > 1e-6 * ratio:
        raise InvalidParameter("dt", dt, f"control_dt={control_dt} must be a whole multiple of "
                                         "the simulation step dt")
    return sub


def run_simulation(robot: Robot, trajectory: str | WipingTask = "wipe1", *,  # noqa: PLR0913
                   dt: float = 1e-4, control_dt: float = 1e-3, force: float = 10.0,
                   friction: Any = "robot", table: Table | None = None,
                   integrator: str = "euler", noise: Any = None, seed: int = 0,
                   progress: bool = False, frame: str | int | None = None,
                   posture: np.ndarray | None = None, bandwidth: float = 50.0,
                   ideal_filter_gains: tuple[float, ...] = (),
                   record_friction: bool = False) -> SimResult:
    """Simulate a wiping task; see :func:`simulate` (this also returns the reference, the
    ideal-filter residuals for ``ideal_filter_gains`` and, with ``record_friction``, the true
    friction impulse per log interval; both take the slower, per-step path)."""
    sub = check_steps(dt, control_dt)
    if not (math.isfinite(force) and force > 0):
        raise InvalidParameter("force", force, "the requested normal force must be > 0 N")
    fid = robot.frame_id(frame)          # first: a typo is FrameNotFound, not "no table"
    if isinstance(trajectory, str):
        # a table the user placed: the built-in square fits it, no automatic set-up needed
        task = builtin_task(trajectory, robot, frame=fid) if table is None else builtin_task(
            trajectory, half_span=min(0.10, 0.25 * min(table.size)))
    else:
        task = trajectory
    if not isinstance(task, WipingTask):
        raise InvalidParameter("trajectory", trajectory, "use wipe1, wipe2 or a WipingTask")
    if table is None:
        table = default_table(robot, fid)
    elif posture is None:
        from forceobs.sim.setup import start_guess

        posture = start_guess(robot)
    ref = plan_reference(robot, task, table, force, control_dt, frame=fid, posture=posture)
    settings = {"trajectory": task.name if isinstance(trajectory, str) else task.to_dict(),
                "task": task.to_dict(), "force": float(force), "table": table.to_dict(),
                "phases": list(PHASES)}
    return _run(robot, ref, table, fid, dt=dt, sub=sub, friction=friction,
                integrator=integrator, noise=noise, seed=seed, progress=progress,
                bandwidth=bandwidth, gains=ideal_filter_gains, settings=settings,
                record_friction=record_friction)


def simulate(robot: Robot, trajectory: str | WipingTask = "wipe1", **kw: Any) -> JointLog:
    """Simulate a wiping task and return its :class:`~forceobs.JointLog` (docs/simulator.md).

    Args:
        robot: The true plant and the control model.
        trajectory: ``"wipe1"``, ``"wipe2"`` or a :class:`WipingTask` with your waypoints.
        dt: Plant step in s (1e-2, 1e-3, 1e-4 in thesis app. A.1); ``control_dt``: control and
            log period in s, a whole multiple of ``dt``.
        force: Requested normal force in N (sets the penetration depth, eq. 4.2).
        friction: True joint friction: ``"robot"`` (the preset; ulna7: Fc = 3 N m,
            Fv = 3 N m s/rad), ``None``, a FrictionModel, a preset name or a JSON path.
        integrator: ``"euler"`` (semi-implicit) or ``"rk4"``.
        noise: On the logged q, v, tau: ``None``, a :class:`Noise`, a dict, a preset name
            (``"encoder"``) or ``"q_std=1e-4,tau_std=0.01"``.
        bandwidth: PD bandwidth in rad/s of the tracking controller.

    Returns:
        The log at the control rate: ``t, q, v, tau`` (``tau[k]`` held over ``[t_k, t_k+1)``),
        ``tau_ext``, ``wrench`` (tool frame origin, world axes), ``contact``, ``phase`` (1..5).

    Raises:
        InvalidParameter: Bad step sizes, force, trajectory, friction, noise, or a reference
            leaving the joint limits.
        ConvergenceError: The inverse kinematics could not reach the path.
    """
    return run_simulation(robot, trajectory, **kw).log


def simulate_reference(robot: Robot, t: np.ndarray, q_ref: np.ndarray, v_ref: np.ndarray,
                       a_ref: np.ndarray, *, dt: float = 1e-4, friction: Any = "robot",
                       integrator: str = "euler", noise: Any = None, seed: int = 0,
                       progress: bool = False, bandwidth: float = 50.0,
                       table: Table | None = None, frame: str | int | None = None,
                       pushes: list | None = None) -> JointLog:
    """Track a given joint reference in free motion (e.g. friction-identification excitation).

    Args:
        t: Uniform control instants in s, shape (N,); their spacing is the control period.
        q_ref: Joint positions (N, nq); v_ref, a_ref: velocities and accelerations (N, nv).
        dt: Plant step in s (the control period must be a whole multiple of it).
        table: Optional table (default: none, free motion).
        pushes: Point forces on links (:class:`~forceobs.sim.pushes.Push` or their dicts); the
            controller does not know them; the truth goes to ``settings["pushes"]``.

    Returns:
        A :class:`~forceobs.JointLog` as :func:`simulate` (``phase`` is 0).
    """
    t = np.asarray(t, float)
    if t.ndim != 1 or len(t) < 2:
        raise InvalidParameter("t", t.shape, "needs at least 2 uniform time samples (s)")
    steps = np.diff(t)
    control_dt = float(steps.mean())
    if np.abs(steps - control_dt).max() > 1e-9 * max(1.0, control_dt) + 1e-12:
        raise InvalidParameter("t", "non-uniform", "control instants must be evenly spaced")
    sub = check_steps(dt, control_dt)
    q_ref, v_ref, a_ref = (np.asarray(x, float) for x in (q_ref, v_ref, a_ref))
    for name, x, w in (("q_ref", q_ref, robot.nq), ("v_ref", v_ref, robot.nv),
                       ("a_ref", a_ref, robot.nv)):
        if x.shape != (len(t), w):
            raise InvalidParameter(name, x.shape, f"needs shape ({len(t)}, {w})")
    ref = Reference(t - t[0], q_ref, v_ref, a_ref)
    fid = robot.frame_id(frame)
    settings: dict[str, Any] = {"trajectory": "reference", "force": 0.0,
                                "table": table.to_dict() if table is not None else None}
    if pushes:
        pushes = parse_pushes(pushes)
        settings["pushes"] = [p.to_dict() for p in pushes]
        # the run's clock starts at 0; the pushes' times are on the reference's clock
        pushes = [dataclasses.replace(p, start=p.start - float(t[0])) for p in pushes]
    res = _run(robot, ref, table, fid, dt=dt, sub=sub, friction=friction, integrator=integrator,
               noise=noise, seed=seed, progress=progress, bandwidth=bandwidth, gains=(),
               settings=settings, pushes=pushes or None)
    res.log.t = res.log.t + t[0]
    if pushes and table is None:     # no table: no wrench at the tool frame to speak of
        res.log.wrench = None
    return res.log


def _run(robot: Robot, ref: Reference, table: Table | None, fid: int, *, dt: float, sub: int,  # noqa: C901, PLR0913, PLR0915
         friction: Any, integrator: str, noise: Any, seed: int, progress: bool,
         bandwidth: float, gains: tuple[float, ...], settings: dict[str, Any],
         record_friction: bool = False, pushes: list | None = None) -> SimResult:
    if integrator not in INTEGRATORS:
        raise InvalidParameter("integrator", integrator, f"use one of {', '.join(INTEGRATORS)}")
    fr = load_friction(friction, robot)
    noise_model: Noise | None = parse_noise(noise)
    plant = Plant(robot, fid, table, fr)
    load = None
    if pushes:
        load = PushLoad(robot, pushes, plant.joint if table is not None else None)
    ctrl = ComputedTorque(robot.model, fr, bandwidth=bandwidth)
    step = plant.euler if integrator == "euler" else plant.rk4
    n, nv = len(ref.t), robot.nv
    Q = np.empty((n, robot.nq))
    V = np.empty((n, nv))
    TAU = np.empty((n, nv))
    TEXT = np.zeros((n, nv))
    W = np.zeros((n, 6))
    C = np.zeros(n, dtype=bool)
    gains = tuple(float(g) for g in gains)
    decay = [math.exp(-g * dt) for g in gains]
    R = [np.zeros((n, nv)) for _ in gains]
    r = [np.zeros(nv) for _ in gains]
    q, v = ref.q[0].copy(), ref.v[0].copy()
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n, file=sys.stderr, unit="step", desc="simulate", mininterval=0.5)
    rq, rv, ra = ref.q, ref.v, ref.a
    update_contact, tau_ext_of, torque = plant.update_contact, plant.tau_ext, ctrl.torque
    fast = integrator == "euler" and not gains and not record_friction
    FI = np.zeros((n, nv)) if record_friction else None
    euler_interval = plant.euler_interval
    for k in range(n):
        update_contact(q, v)
        te = tau_ext_of(q)
        tau = torque(q, v, rq[k], rv[k], ra[k], te)
        Q[k], V[k], TAU[k], TEXT[k] = q, v, tau, te
        W[k, :3] = plant.force
        C[k] = plant.in_contact
        if load is not None:    # pushes: held over the interval, unknown to the controller
            te_push, pushing = load.apply(plant.fext, float(ref.t[k]), q)
            TEXT[k] += te_push
            C[k] |= pushing
        for j in range(len(gains)):
            R[j][k] = r[j]
        if bar is not None and k % 200 == 0:
            bar.update(min(200, n - bar.n))
        if k == n - 1:
            break
        if fast:
            q, v = euler_interval(q, v, tau, dt, sub)
            if not np.abs(v).max() < 1e3:     # also catches NaN (max propagates it)
                raise InvalidParameter("dt", dt, f"the simulation diverged near t = "
                                                 f"{ref.t[k]:.4f} s; use a smaller step")
            continue
        for i in range(sub):
            if gains:
                if i:
                    update_contact(q, v)
                te_i = te if i == 0 else tau_ext_of(q)
                for j, e in enumerate(decay):
                    r[j] = e * r[j] + (1.0 - e) * te_i
                q, v, tf = step(q, v, tau, dt, True)
            else:
                q, v, tf = step(q, v, tau, dt, i == 0)
            if FI is not None:
                FI[k] += tf * dt
            if not np.abs(v).max() < 1e3:     # also catches NaN (max propagates it)
                raise InvalidParameter("dt", dt, f"the simulation diverged at t = "
                                                 f"{ref.t[k] + (i + 1) * dt:.4f} s; use a "
                                                 "smaller step or the rk4 integrator")
    if bar is not None:
        bar.update(n - bar.n)
        bar.close()
    # the moment of a point force about the frame origin is zero: W[:, 3:] stays 0
    Qm, Vm, TAUm = Q, V, TAU
    if noise_model is not None:
        Qm, Vm, TAUm = noise_model.apply(Q, V, TAU, np.random.default_rng(seed))
    settings = {"robot": _robot_id(robot), **_robot_extras(robot), **settings,
                "friction": fr.to_dict() if fr is not None else None,
                "dt": dt, "control_dt": dt * sub, "integrator": integrator,
                "controller": {"kind": "computed-torque+pd", "bandwidth": bandwidth,
                               "damping_ratio": ctrl.damping_ratio, "contact_feedforward": True},
                "noise": noise_model.to_dict() if noise_model is not None else None,
                "seed": seed, "frame": robot.model.frames[fid].name, "torque_hold": "zoh"}
    log = JointLog(ref.t.copy(), Qm, Vm, TAUm, TEXT, W, C, ref.phase.copy(),
                   joint_names=robot.dof_names, frame=robot.model.frames[fid].name,
                   settings=settings)
    return SimResult(log, ref, dict(zip(gains, R, strict=True)), plant.stick_steps, FI)
