"""Drive a :class:`~plant.model.Plant`: motion, pushes, the controller at the log rate, the log.

The controller runs once per log sample on what the drives measure (quantised position, noisy
velocity): computed torque with MuJoCo's own mass matrix and bias forces,
``tau = M(q) qdd_d + c(q, v) + (M(q) + m_min I) (w^2 (q_d - q) + 2 w (v_d - v))`` (``m_min``
a stiffness a light wrist joint keeps against its friction), held (zero-order hold) while
MuJoCo integrates ``substeps`` finer steps. The logged torque is that command (what a drive
reports) with noise and quantisation; the controller does not know the friction or the pushes.

A push is a force at a point of a link's collision surface (MuJoCo's ``mj_applyFT``: the force at
that point, world axes), ramped in and out, pointing into the surface inside a friction cone.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from types import SimpleNamespace

import mujoco
import numpy as np

from .model import Plant, tangent_pair


@dataclass(frozen=True)
class Sensors:
    """What the drives report. Positions: an encoder of ``counts`` per turn; velocities: the true
    velocity plus white noise ``v_std`` rad/s; torques: the command plus white noise ``tau_std``
    N m, quantised to ``tau_step`` N m."""

    counts: int = 2 ** 19
    v_std: float = 2.5e-4
    tau_std: float = 0.02
    tau_step: float = 1e-3


@dataclass(frozen=True)
class PushSpec:
    """One push: ``body`` (link name), ``point`` (m, link frame) on its surface, ``normal`` (the
    outward surface normal there, link frame), ``force`` (N, link frame: a constant direction on
    the link), ``start``/``duration``/``rise`` in s (linear ramps of ``rise`` in and out)."""

    body: str
    point: tuple[float, float, float]
    normal: tuple[float, float, float]
    force: tuple[float, float, float]
    start: float
    duration: float
    rise: float = 0.05

    def scale(self, t: float) -> float:
        """The push's magnitude as a fraction of its full force at time t."""
        a = (t - self.start) / self.rise
        b = (self.start + self.duration - t) / self.rise
        return float(np.clip(min(a, b), 0.0, 1.0))


def sample_push(plant: Plant, rng: np.random.Generator, *, start: float, duration: float,
                bodies: list[str] | None = None, force_range=(10.0, 50.0), mu: float = 0.5,
                rise: float = 0.05, motion: Motion | None = None) -> PushSpec:
    """A push on a random link (uniform over ``bodies``), at a point drawn by area from its
    collision surface, the force into the surface at a uniform angle inside the cone ``mu``.
    With ``motion``: only at a point a probe can touch (:class:`~plant.model.Exposure`) at every
    25 ms of the push along that motion (a link inside another's shell is never pushed)."""
    bodies = bodies or plant.bodies
    check = None
    if motion is not None:
        d = mujoco.MjData(plant.model)
        check = []
        for t in np.arange(start, start + duration + 1e-9, 0.025):
            d.qpos[:] = motion.at(float(t))[0]
            mujoco.mj_kinematics(plant.model, d)
            check.append((d.xpos.copy(), d.xmat.copy()))
    for _ in range(1000):
        body = bodies[int(rng.integers(len(bodies)))]
        mesh = plant.surfaces[body]
        areas = mesh.area_faces
        face = int(rng.choice(len(areas), p=areas / areas.sum()))
        a, b = rng.uniform(size=2)
        if a + b > 1:
            a, b = 1 - a, 1 - b
        tri = mesh.vertices[mesh.faces[face]]
        point = tri[0] + a * (tri[1] - tri[0]) + b * (tri[2] - tri[0])
        normal = np.asarray(mesh.face_normals[face])
        if check is None or not _hidden_along(plant, body, point, normal, check):
            break
    else:
        raise RuntimeError(f"no point a probe can touch on {bodies} in 1000 draws")
    # a direction inside the cone around -normal, uniform in solid angle
    cos_max = 1.0 / np.sqrt(1.0 + mu * mu)
    cz = rng.uniform(cos_max, 1.0)
    phi = rng.uniform(0.0, 2 * np.pi)
    t1, t2 = tangent_pair(normal)
    sz = np.sqrt(1 - cz * cz)
    direction = -cz * normal + sz * (np.cos(phi) * t1 + np.sin(phi) * t2)
    force = rng.uniform(*force_range) * direction
    return PushSpec(body, tuple(point), tuple(normal), tuple(force), start, duration, rise)


def _hidden_along(plant: Plant, body: str, point: np.ndarray, normal: np.ndarray,
                  poses: list[tuple[np.ndarray, np.ndarray]]) -> bool:
    """Whether ``point`` of ``body`` is hidden at any of ``poses`` (MuJoCo's xpos, xmat)."""
    exp = plant.exposure()
    d = SimpleNamespace()
    bid = plant.body_id(body)
    for xpos, xmat in poses:
        d.xpos, d.xmat = xpos, xmat
        if exp.hidden(d, bid, point[None], normal[None])[0]:
            return True
    return False


@dataclass(frozen=True)
class Motion:
    """Each joint ``q0 + amplitude (sin(2 pi f t + phase) - sin(phase))``, rad."""

    q0: np.ndarray
    amplitude: np.ndarray
    frequency: np.ndarray
    phase: np.ndarray

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        w = 2 * np.pi * self.frequency
        arg = w * t + self.phase
        q = self.q0 + self.amplitude * (np.sin(arg) - np.sin(self.phase))
        return q, self.amplitude * w * np.cos(arg), -self.amplitude * w * w * np.sin(arg)


def random_motion(plant: Plant, rng: np.random.Generator, *, amplitude=(0.1, 0.25),
                  frequency=(0.3, 0.6)) -> Motion:
    """A posture in the middle half of the joint ranges, each joint a sinusoid around it."""
    lo, hi = plant.model.jnt_range[:, 0], plant.model.jnt_range[:, 1]
    n = plant.nv
    return Motion(lo + (hi - lo) * rng.uniform(0.25, 0.75, n), rng.uniform(*amplitude, n),
                  rng.uniform(*frequency, n), rng.uniform(0, 2 * np.pi, n))


@dataclass
class Run:
    """A simulated log: the sampled signals and the truth (pushes, external joint torques)."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    q_true: np.ndarray
    v_true: np.ndarray
    tau_ext: np.ndarray          # (N, nv) J^T f at the samples (the push at t_k)
    push_index: np.ndarray       # (N,) index of the active push, -1 none
    pushes: list[PushSpec]
    stuck: np.ndarray | None = None   # (N, nv) the joint stuck (static friction) after t_k

    def write(self, path: Path, plant: Plant, settings: dict) -> None:
        """The log as forceobs reads it (docs/logs.md) plus the pushes' truth."""
        n = len(self.pushes)
        with open(path, "wb") as fh:
            np.savez(fh, t=self.t, q=self.q, v=self.v, tau=self.tau, tau_ext=self.tau_ext,
                     contact=self.push_index >= 0,
                     joint_names=np.array(plant.joint_names, dtype=str),
                     settings=np.array(json.dumps(settings)),
                     push_index=self.push_index,
                     push_body=np.array([p.body for p in self.pushes] or [""], dtype=str)[:n],
                     push_point=np.array([p.point for p in self.pushes]).reshape(n, 3),
                     push_force=np.array([p.force for p in self.pushes]).reshape(n, 3),
                     push_window=np.array([[p.start, p.start + p.duration, p.rise]
                                           for p in self.pushes]).reshape(n, 3))


def simulate(plant: Plant, motion: Motion, pushes: list[PushSpec], *, duration: float,
             rate: float = 1000.0, sensors: Sensors = Sensors(), omega: float = 20.0,
             m_min: float = 0.05, rng: np.random.Generator) -> Run:
    """Run the arm for ``duration`` s, logging at ``rate`` Hz (an integer number of MuJoCo steps
    per sample), the pushes applied where they are active."""
    m = plant.model
    sub = int(round(1.0 / (rate * m.opt.timestep)))
    if abs(sub * m.opt.timestep * rate - 1.0) > 1e-9:
        raise ValueError(f"log rate {rate} Hz is not a multiple of the step {m.opt.timestep} s")
    dt = sub * m.opt.timestep
    n = int(round(duration / dt)) + 1
    nv = m.nv
    d = mujoco.MjData(m)
    ctl = mujoco.MjData(m)                      # the controller's own model evaluation
    q_d, v_d, _ = motion.at(0.0)
    d.qpos[:] = q_d
    d.qvel[:] = v_d
    mujoco.mj_forward(m, d)
    step_q = 2 * np.pi / sensors.counts
    ids = [plant.body_id(p.body) for p in pushes]
    out = {k: np.zeros((n, nv)) for k in ("q", "v", "tau", "qt", "vt", "ext")}
    stuck = np.zeros((n, nv), bool)
    full = 0.99 * np.asarray(plant.fc, float)
    push_index = np.full(n, -1)
    mass = np.zeros((nv, nv))
    jacp = np.zeros((3, nv))

    def push_qfrc(time: float, data: mujoco.MjData, into: np.ndarray) -> int:
        """Add the active push's J^T f at ``time`` to ``into``; its index or -1."""
        for i, p in enumerate(pushes):
            s = p.scale(time)
            if s > 0:
                bid = ids[i]
                rot = data.xmat[bid].reshape(3, 3)
                pw = data.xpos[bid] + rot @ np.asarray(p.point)
                fw = s * (rot @ np.asarray(p.force))
                mujoco.mj_jac(m, data, jacp, None, pw, bid)
                into += jacp.T @ fw
                return i
        return -1

    for k in range(n):
        t = k * dt
        # what the drives measure at t_k
        qm = np.round(d.qpos / step_q) * step_q
        vm = d.qvel + rng.normal(0.0, sensors.v_std, nv)
        q_d, v_d, a_d = motion.at(t)
        ctl.qpos[:] = qm
        ctl.qvel[:] = vm
        mujoco.mj_fwdPosition(m, ctl)
        mujoco.mj_fwdVelocity(m, ctl)
        mujoco.mj_fullM(m, ctl, mass)
        fb = omega * omega * (q_d - qm) + 2 * omega * (v_d - vm)
        tau = mass @ (a_d + fb) + ctl.qfrc_bias + m_min * fb
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        ext = np.zeros(nv)
        push_index[k] = push_qfrc(t, d, ext)
        out["q"][k], out["v"][k] = qm, vm
        out["tau"][k] = tau
        out["qt"][k], out["vt"][k] = d.qpos, d.qvel
        out["ext"][k] = ext
        lo, hi = np.full(nv, np.inf), np.full(nv, -np.inf)
        for j in range(sub):
            ts = t + j * m.opt.timestep
            applied = tau - plant.f0
            if j:
                mujoco.mj_kinematics(m, d)
                mujoco.mj_comPos(m, d)
            push_qfrc(ts + 0.5 * m.opt.timestep, d, applied)
            d.qfrc_applied[:] = applied
            mujoco.mj_step(m, d)
            # the friction torque (the only constraint: no contacts, no limits)
            lo, hi = np.minimum(lo, d.qfrc_constraint), np.maximum(hi, d.qfrc_constraint)
        # static friction holds the joint: its friction below the full Fc at some step, or both
        # signs within the sample (a slipping joint feels -Fc sign(v) throughout)
        stuck[k] = (full > 0) & ~((lo >= full) | (hi <= -full))
    tau_log = out["tau"] + rng.normal(0.0, sensors.tau_std, (n, nv))
    if sensors.tau_step > 0:
        tau_log = np.round(tau_log / sensors.tau_step) * sensors.tau_step
    return Run(np.arange(n) * dt, out["q"], out["v"], tau_log, out["qt"], out["vt"], out["ext"],
               push_index, list(pushes), stuck)


def settings_of(plant: Plant, motion: Motion, sensors: Sensors, seed: int) -> dict:
    """What a run was made with (JSON), for the log's ``settings``."""
    return {"plant": "mujoco " + mujoco.__version__, "robot": plant.name, "seed": seed,
            "sensors": asdict(sensors), "timestep": float(plant.model.opt.timestep),
            "motion": {k: np.asarray(v).tolist() for k, v in asdict(motion).items()}}


def cli_env() -> dict[str, str]:
    """The environment the benchmarks run ``python -m forceobs`` in: this checkout's ``src``
    first on the path, one BLAS thread (as the command takes itself)."""
    import os

    src = str(Path(__file__).resolve().parents[2] / "src")
    return dict(os.environ, PYTHONPATH=src + os.pathsep + os.environ.get("PYTHONPATH", ""),
                OPENBLAS_NUM_THREADS="1")
