"""The MuJoCo plant of the contact benchmarks (benchmarks/plant) is what it says: a pendulum
written here moves as derived by hand (period, Coulomb stop and stick, viscous decay with the
armature), the controller's logged torque is the pendulum's inverse dynamics, a push's joint
torque is r x f, and on the ulna7 plant the logged torque equals the robot's stated model
(inertia, armature, friction law) wherever the joints slip, to the integration error."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")
pytest.importorskip("trimesh")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from plant.model import Plant, build_plant, set_joint_terms  # noqa: E402
from plant.run import Motion, PushSpec, Sensors, simulate  # noqa: E402

MASS, LENGTH, IZZ = 2.0, 0.5, 0.01      # point-like bob: inertia about the hinge m l^2 + Izz
G = 9.81
EXACT = Sensors(counts=2 ** 50, v_std=0.0, tau_std=0.0, tau_step=0.0)


def pendulum(gravity: bool, fc=0.0, fv=0.0, armature=0.0, timestep=2.5e-4) -> Plant:
    """A hinge about world y at the origin, its bob at (0, 0, -LENGTH) when q = 0."""
    xml = f"""<mujoco><option timestep="{timestep}" integrator="implicitfast"
      gravity="0 0 {-G if gravity else 0}"/>
      <worldbody><body name="arm"><joint name="hinge" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 {-LENGTH}" mass="{MASS}" diaginertia="{IZZ} {IZZ} {IZZ}"/>
        <geom type="sphere" size="0.05" pos="0 0 {-LENGTH}" contype="0" conaffinity="0"/>
      </body></worldbody></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    set_joint_terms(m, np.array([fc]), np.array([fv]), np.array([armature]))
    return Plant("pendulum", m, ["hinge"], np.array([fc]), np.array([fv]), np.zeros(1),
                 bodies=["arm"], rigid={"arm": "arm"})


def free_run(plant: Plant, q0: float, v0: float, seconds: float):
    m, d = plant.model, mujoco.MjData(plant.model)
    d.qpos[0], d.qvel[0] = q0, v0
    n = int(round(seconds / m.opt.timestep))
    q, v = np.zeros(n + 1), np.zeros(n + 1)
    q[0], v[0] = q0, v0
    for k in range(n):
        mujoco.mj_step(m, d)
        q[k + 1], v[k + 1] = d.qpos[0], d.qvel[0]
    return np.arange(n + 1) * m.opt.timestep, q, v


def test_small_oscillation_period_and_energy():
    inertia = MASS * LENGTH ** 2 + IZZ
    t, q, v = free_run(pendulum(True), 0.05, 0.0, 3.0)
    # period of the linearized pendulum, with the amplitude correction 1 + theta0^2 / 16
    period = 2 * np.pi * np.sqrt(inertia / (MASS * G * LENGTH)) * (1 + 0.05 ** 2 / 16)
    up = np.flatnonzero((q[:-1] < 0) & (q[1:] >= 0))
    crossings = t[up] - q[up] / (q[up + 1] - q[up]) * (t[1] - t[0])
    measured = np.mean(np.diff(crossings))
    assert measured == pytest.approx(period, rel=2e-4)
    energy = 0.5 * inertia * v ** 2 + MASS * G * LENGTH * (1 - np.cos(q))
    assert np.ptp(energy) / energy[0] < 2e-3


def test_coulomb_friction_stops_and_holds():
    """No gravity: a slipping joint decelerates at Fc / (I + armature), then sticks."""
    fc, arm = 0.5, 0.05
    inertia = MASS * LENGTH ** 2 + IZZ + arm
    t, q, v = free_run(pendulum(False, fc=fc, armature=arm), 0.0, 1.0, 1.5)
    stop = inertia * 1.0 / fc
    slip = t < 0.9 * stop
    np.testing.assert_allclose(v[slip], 1.0 - fc / inertia * t[slip], atol=2e-3)
    assert np.all(np.abs(v[t > 1.1 * stop]) < 1e-3)
    assert q[-1] == pytest.approx(0.5 * stop, rel=0.01)          # v0^2 / (2 a)


def test_viscous_decay_with_armature():
    fv, arm = 0.3, 0.1
    inertia = MASS * LENGTH ** 2 + IZZ + arm
    t, q, v = free_run(pendulum(False, fv=fv, armature=arm), 0.0, 1.0, 2.0)
    np.testing.assert_allclose(v, np.exp(-fv / inertia * t), atol=2e-4)


def test_logged_torque_is_the_inverse_dynamics_and_push_is_r_cross_f():
    plant = pendulum(True)
    inertia = MASS * LENGTH ** 2 + IZZ
    motion = Motion(np.array([0.3]), np.array([0.2]), np.array([0.5]), np.array([0.7]))
    # a push at the bob, along world x: torque about y = (r x f)_y = r_z f_x
    push = PushSpec("arm", (0.0, 0.0, -LENGTH), (0.0, 0.0, -1.0), (10.0, 0.0, 0.0),
                    start=0.4, duration=0.5, rise=0.05)
    run = simulate(plant, motion, [push], duration=1.2, sensors=EXACT,
                   rng=np.random.default_rng(0))
    qd = np.array([motion.at(t) for t in run.t])          # (n, 3, 1): q, v, a desired
    # the controller tracks closely: its torque is I qdd + m g l sin(q) plus a small PD part
    ideal = inertia * qd[:, 2, 0] + MASS * G * LENGTH * np.sin(run.q_true[:, 0])
    before = run.t < push.start          # after it, the PD part fights the push
    assert np.max(np.abs(run.tau[before, 0] - ideal[before])) < 0.02
    assert np.max(np.abs(run.q_true[before, 0] - qd[before, 0, 0])) < 1e-4
    # the push's joint torque: the force is fixed in the link frame; at angle q the bob
    # is at (-l sin q, -l cos q) in (x, z) and the force (10 cos q, -10 sin q)... about y:
    q = run.q_true[:, 0]
    scale = np.array([push.scale(t) for t in run.t])
    r = np.stack([-LENGTH * np.sin(q), np.zeros_like(q), -LENGTH * np.cos(q)], axis=1)
    f = 10.0 * scale[:, None] * np.stack([np.cos(q), np.zeros_like(q), -np.sin(q)], axis=1)
    expected = np.cross(r, f)[:, 1]
    np.testing.assert_allclose(run.tau_ext[:, 0], expected, atol=1e-9)
    assert np.max(np.abs(expected)) == pytest.approx(5.0, rel=1e-6)   # l |f|, r _|_ f


def test_encoder_quantisation_and_noise_levels():
    plant = pendulum(True)
    motion = Motion(np.array([0.3]), np.array([0.2]), np.array([0.5]), np.array([0.7]))
    sensors = Sensors(counts=2 ** 12, v_std=1e-3, tau_std=0.05, tau_step=0.01)
    run = simulate(plant, motion, [], duration=2.0, sensors=sensors,
                   rng=np.random.default_rng(1))
    step = 2 * np.pi / 2 ** 12
    np.testing.assert_allclose(run.q / step, np.round(run.q / step), atol=1e-9)
    assert np.max(np.abs(run.q - run.q_true)) <= step / 2 + 1e-12
    assert np.std(run.v - run.v_true) == pytest.approx(1e-3, rel=0.1)
    np.testing.assert_allclose(run.tau / 0.01, np.round(run.tau / 0.01), atol=1e-6)


def test_ulna7_plant_is_the_stated_model_where_joints_slip():
    """MuJoCo's motion of the ulna7 plant against forceobs's stated model (Pinocchio with the
    robot's inertias, armature, Coulomb-viscous law): M(q) (v_k+1 - v_k) / dt equals
    tau - C v - g - tau_f at samples where every joint slips (the declared difference: at rest
    MuJoCo's friction sticks, the model's smoothed sign does not)."""
    import pinocchio as pin

    import forceobs

    plant = build_plant("ulna7")
    robot = forceobs.load_robot("ulna7")
    rng = np.random.default_rng(3)
    n = plant.nv
    lo, hi = plant.model.jnt_range[:, 0], plant.model.jnt_range[:, 1]
    motion = Motion(lo + (hi - lo) * rng.uniform(0.3, 0.7, n), np.full(n, 0.4),
                    rng.uniform(0.4, 0.6, n), rng.uniform(0, 2 * np.pi, n))
    run = simulate(plant, motion, [], duration=1.5, sensors=EXACT, rng=rng)
    dt = run.t[1] - run.t[0]
    pm, pd = robot.model, robot.model.createData()
    errs = []
    for k in range(0, len(run.t) - 1, 5):
        if np.min(np.abs(run.v_true[k:k + 2])) < 0.05:
            continue
        # the model at the step's midpoint (second order in dt)
        q = 0.5 * (run.q_true[k] + run.q_true[k + 1])
        v = 0.5 * (run.v_true[k] + run.v_true[k + 1])
        mass = pin.crba(pm, pd, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        h = pin.rnea(pm, pd, q, v, np.zeros(n))
        fr = robot.friction           # the stated law, written out: ulna7 smooths the sign
        tau_f = fr.Fc * np.tanh(v / fr.velocity_scale) + fr.Fv * v + fr.F0
        errs.append(mass @ (run.v_true[k + 1] - run.v_true[k]) / dt - (run.tau[k] - h - tau_f))
    errs = np.array(errs)
    assert len(errs) > 20
    # friction alone is 3 N m + 3 N m s/rad * v on every joint; what is left (0.05 N m at most,
    # on the light wrist) is the integration's: implicit damping and friction over 4 steps
    assert np.max(np.abs(errs)) < 0.1


def test_verdict_noise_is_the_window_estimate_noise():
    """The verdict's noise per joint (``Judge.sigma``) is the spread of the external torque a
    window of the log gives by momentum balance, here on the pendulum (no push, the exact model
    written out): (I (v_b - v_a) - dt sum(tau_k - m g l sin q_k)) / w."""
    import trimesh
    from plant.verdict import WINDOW, Judge

    plant = pendulum(True)
    plant.surfaces = {"arm": trimesh.creation.icosphere(radius=0.05)}
    sensors = Sensors(counts=2 ** 24, v_std=2e-3, tau_std=0.05, tau_step=0.0)
    motion = Motion(np.array([0.3]), np.array([0.2]), np.array([0.5]), np.array([0.7]))
    run = simulate(plant, motion, [], duration=20.0, sensors=sensors,
                   rng=np.random.default_rng(2))
    inertia = MASS * LENGTH ** 2 + IZZ
    dt = run.t[1] - run.t[0]
    nw = int(round(WINDOW / dt))
    est = []
    for a in range(0, len(run.t) - nw - 1, nw):
        b = a + nw
        drive = run.tau[a:b, 0] - MASS * G * LENGTH * np.sin(run.q[a:b, 0])
        est.append((inertia * (run.v[b, 0] - run.v[a, 0]) - dt * drive.sum()) / WINDOW)
    judge = Judge(plant, sensors, 1.0 / dt, spacing=0.02)
    sigma = judge.sigma(np.array([0.3]))[0]
    # 2000 windows: the sample std is within ~3 % of the true one (1 sigma ~1.6 %)
    assert np.std(est) == pytest.approx(sigma, rel=0.08)
    assert abs(np.mean(est)) < 4 * sigma / np.sqrt(len(est))


def test_verdict_a_push_on_the_first_link_is_not_observable():
    """On ulna7's first link a push loads joint 1 only: one equation per window for three force
    components, so neither force nor point is determined (hand count, no estimator)."""
    from plant.run import sample_push
    from plant.verdict import Judge

    plant = build_plant("ulna7")
    rng = np.random.default_rng(4)
    n = plant.nv
    lo, hi = plant.model.jnt_range[:, 0], plant.model.jnt_range[:, 1]
    motion = Motion(lo + (hi - lo) * rng.uniform(0.3, 0.7, n), np.full(n, 0.1),
                    np.full(n, 0.5), rng.uniform(0, 2 * np.pi, n))
    push = sample_push(plant, rng, start=0.1, duration=0.4, bodies=["link1"])
    run = simulate(plant, motion, [push], duration=0.6, rng=rng)
    assert np.all(run.tau_ext[:, 1:] == 0) and np.abs(run.tau_ext[:, 0]).max() > 0
    v = Judge(plant, Sensors(), 1000.0, spacing=0.02).judge(run, 0)
    assert not v.observable and v.point_std == np.inf and v.force_std == np.inf


def _two_bodies(xml_geoms: str) -> Plant:
    """A hinge arm with the given geoms (MJCF), for the exposure tests."""
    xml = f"""<mujoco><worldbody>{xml_geoms}</worldbody></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    return Plant("bodies", m, [m.joint(i).name for i in range(m.njnt)], np.zeros(m.nv),
                 np.zeros(m.nv), np.zeros(m.nv))


def test_exposure_hides_what_a_probe_cannot_touch():
    """A sphere inside a box is hidden everywhere; of two cylinders end to end (radius 0.05 on
    one of 0.04), the smaller one's cap where they meet is hidden, the larger one's cap is
    exposed outside radius 0.04 and hidden inside it; the sides are exposed."""
    plant = _two_bodies("""
      <body name="a"><joint name="ja" type="hinge" axis="0 0 1"/>
        <geom type="cylinder" size="0.05 0.1" pos="0 0 0.1"/>
        <geom type="box" size="0.2 0.2 0.2" pos="1 0 0"/>
        <body name="b" pos="0 0 0.2"><joint name="jb" type="hinge" axis="0 0 1"/>
          <geom type="cylinder" size="0.04 0.1" pos="0 0 0.1"/>
          <geom type="sphere" size="0.05" pos="1 0 -0.2"/>
        </body></body>""")
    m = plant.model
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    exp = plant.exposure()
    a, b = plant.body_id("a"), plant.body_id("b")
    down, up, side = np.array([0, 0, -1.0]), np.array([0, 0, 1.0]), np.array([1.0, 0, 0])
    # b's sphere inside a's box (body b's frame: the sphere at (1, 0, -0.2))
    sphere = np.array([[1.05, 0, -0.2], [1, 0, -0.15], [0.95, 0, -0.2]])
    assert exp.hidden(d, b, sphere, sphere - [1, 0, -0.2]).all()
    # b's bottom cap (z = 0 in b) lies on a's top cap: hidden; b's side exposed
    assert exp.hidden(d, b, np.array([[0.02, 0, 0.0]]), down[None]).all()
    assert not exp.hidden(d, b, np.array([[0.04, 0, 0.1]]), side[None]).any()
    # a's top cap (z = 0.2 in a): under b inside r 0.04, open beyond it
    top = np.array([[0.01, 0, 0.2], [0.035, 0, 0.2], [0.045, 0, 0.2], [0.049, 0, 0.2]])
    np.testing.assert_array_equal(exp.hidden(d, a, top, np.tile(up, (4, 1))),
                                  [True, True, False, False])


def test_ulna7_link7_is_never_pushed():
    """ulna7's link7 (radius 32 mm, 0-50 mm along its axis) turns inside link6's cylinder
    (35 mm, 0-60 mm, the same origin: its URDF): a probe touches none of it, so the plant puts
    no push there; the pushes it draws on link6 and link7 all land on link6, where exposed."""
    from plant.run import random_motion, sample_push

    plant = build_plant("ulna7")
    rng = np.random.default_rng(3)
    motion = random_motion(plant, rng)
    pushes = [sample_push(plant, rng, start=0.5, duration=0.6, bodies=["link6", "link7"],
                          motion=motion) for _ in range(20)]
    assert {p.body for p in pushes} == {"link6"}
    d = mujoco.MjData(plant.model)
    d.qpos[:] = motion.at(0.8)[0]
    mujoco.mj_kinematics(plant.model, d)
    mesh = plant.surfaces["link7"]
    pts = mesh.triangles_center
    assert plant.exposure().hidden(d, plant.body_id("link7"), pts, mesh.face_normals).all()
    pts6 = np.array([p.point for p in pushes])
    assert not plant.exposure().hidden(d, plant.body_id("link6"), pts6,
                                       np.array([p.normal for p in pushes])).any()


def test_stuck_is_the_plant_holding_the_joint():
    """A pendulum held by the controller at rest sticks at every sample (its friction below
    Fc); one swung fast slips wherever it moves faster than 0.05 rad/s, and sticks only near
    its turning points."""
    plant = pendulum(True, fc=0.5)
    rest = Motion(np.array([0.3]), np.array([0.0]), np.array([0.5]), np.array([0.0]))
    run = simulate(plant, rest, [], duration=0.5, sensors=EXACT, rng=np.random.default_rng(0))
    assert run.stuck[5:].all()
    swing = Motion(np.array([0.0]), np.array([0.5]), np.array([1.0]), np.array([0.0]))
    run = simulate(plant, swing, [], duration=2.0, sensors=EXACT, rng=np.random.default_rng(0))
    fast = np.abs(run.v_true[:, 0]) > 0.05
    assert fast.mean() > 0.9 and not run.stuck[fast, 0].any()
    assert run.stuck[:, 0].mean() < 0.05
