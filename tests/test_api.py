"""The public API of docs/api.md: the top-level names, the verb scheme, the names that moved,
and Robot.from_model against a two-link arm derived by hand and against load_robot."""

from __future__ import annotations

import importlib
import inspect
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import forceobs
from forceobs import FrameNotFound, InvalidParameter, JointLog, Robot, RobotModelError
from forceobs.model.sources import shipped_robots_dir

#: The top level as docs/api.md lists it (the arm observer and the contact API).
DOCUMENTED = {
    # robot, log, friction
    "Robot", "RobotDescription", "Dynamics", "load_robot", "available_robots",
    "JointLog", "load_log", "FrictionModel", "CoulombViscous", "load_friction",
    # the observer
    "MomentumObserver", "estimate_residual", "WrenchEstimator", "WrenchEstimate",
    "estimate_wrench",
    # contact anywhere on the arm
    "ContactDetector", "detect_contact", "ContactLocalizer", "localize_contact",
    # ground truth, sweeps, identification, view
    "simulate", "run_sweep", "SweepSettings", "SweepResult", "identify_friction", "FrictionFit",
    "View", "save_run_html",
    # errors
    "ForceobsError", "ForceobsWarning", "ConvergenceError", "DescriptionError", "FrameNotFound",
    "InvalidParameter", "LogError", "RobotModelError", "UnknownRobot",
    "__version__",
}

#: Where the names the top level had before lived afterwards (docs/api.md, CHANGELOG.md).
MOVED = {
    "momentum_residual": ("forceobs", "estimate_residual"),
    "PRESETS": ("forceobs.friction", "PRESETS"),
    "simulate_reference": ("forceobs.sim", "simulate_reference"),
    "Table": ("forceobs.sim", "Table"),
    "WipingTask": ("forceobs.sim", "WipingTask"),
    "builtin_task": ("forceobs.sim", "builtin_task"),
    "design_excitation": ("forceobs.identification", "design_excitation"),
    "adapt_coulomb": ("forceobs.identification", "adapt_coulomb"),
    "PairEstimator": ("forceobs.sensors.pair", "PairEstimator"),
    "PairGeometry": ("forceobs.sensors.pair", "PairGeometry"),
    "CompliantSensor": ("forceobs.sensors.flange", "CompliantSensor"),
    "PointSurfaceDetector": ("forceobs.sensors.flange", "PointSurfaceDetector"),
    "design_large_sensor": ("forceobs.sensors.flange", "design_large_sensor"),
    "ForcePlate": ("forceobs.sensors.ft", "ForcePlate"),
    "compare_with_sensor": ("forceobs.sensors.ft", "compare_with_sensor"),
    "identify_tool_load": ("forceobs.sensors.ft", "identify_tool_load"),
    "StewartPlatform": ("forceobs.sensors.stewart", "StewartPlatform"),
    "estimate_stewart_wrench": ("forceobs.sensors.stewart", "estimate_stewart_wrench"),
    "shell_contact": ("forceobs.sensors.stewart", "estimate_shell_contact"),
}


def test_the_top_level_is_the_documented_one():
    assert set(forceobs.__all__) == DOCUMENTED
    assert forceobs.__all__ == sorted(forceobs.__all__)
    assert len(forceobs.__all__) == 37          # was 51 names besides __version__


def test_docs_api_lists_the_top_level():
    """The table under "What to import" in docs/api.md names every top-level name, no other."""
    text = (Path(__file__).parents[1] / "docs" / "api.md").read_text(encoding="utf-8")
    section = text.split("## What to import", 1)[1].split("```", 1)[0]
    rows = [line for line in section.splitlines() if line.startswith("| ") and "---" not in line]
    named = {n for line in rows[1:] for n in re.findall(r"`([A-Za-z_]\w*)`", line)}
    assert named == DOCUMENTED - {"__version__"}


def test_the_contact_api_at_the_top_is_the_subpackages():
    from forceobs.observers import contact

    for name in ("ContactDetector", "ContactLocalizer", "detect_contact", "localize_contact"):
        assert getattr(forceobs, name) is getattr(contact, name)


@pytest.mark.parametrize("old", sorted(MOVED))
def test_a_name_that_moved_says_where_it_went(old):
    module, new = MOVED[old]
    with pytest.raises(AttributeError, match=re.escape(f"is now {module}.{new} ")):
        getattr(forceobs, old)
    assert getattr(importlib.import_module(module), new) is not None


def test_the_old_verbs_are_gone_from_their_packages():
    from forceobs import observers
    from forceobs.observers import contact
    from forceobs.sensors import stewart

    for pkg, old in [(observers, "momentum_residual"), (contact, "detect"),
                     (contact, "detect_log"), (contact, "localize"), (contact, "localize_two"),
                     (stewart, "shell_contact"), (stewart, "shell_contact_normal"),
                     (stewart, "shell_contact_free")]:
        attr = getattr(pkg, old, None)       # contact.detect, .localize: the modules remain
        assert attr is None or inspect.ismodule(attr), (pkg.__name__, old)
        assert old not in pkg.__all__


def test_top_level_functions_follow_the_verb_scheme():
    verbs = ("estimate_", "detect_", "localize_", "load_", "identify_", "run_", "save_",
             "available_", "simulate")
    for name in forceobs.__all__:
        obj = getattr(forceobs, name)
        if inspect.isfunction(obj):
            assert name.startswith(verbs), name
        elif inspect.isclass(obj):
            assert name[0].isupper(), name


# ------------------------------------------------------------------ Robot.from_model
M1, C1, L1, I1 = 3.0, 0.2, 0.5, 0.04        # link 1: mass kg, COM and length m, Iyy kg m^2
M2, C2, L2, I2 = 2.0, 0.25, 0.4, 0.02
A1, A2 = 0.1, 0.05                          # rotor inertias kg m^2
G = 9.81


def two_link_model() -> pin.Model:
    """Two revolute joints about y, links along x, gravity -z: q1 = q2 = 0 is horizontal, a
    positive angle turns the link down (y x x = -z)."""
    model = pin.Model()
    model.name = "two_link"
    j1 = model.addJoint(0, pin.JointModelRY(), pin.SE3.Identity(), "j1")
    model.appendBodyToJoint(j1, pin.Inertia(M1, np.array([C1, 0, 0]), np.diag([0.01, I1, I1])),
                            pin.SE3.Identity())
    model.addJointFrame(j1)
    j2 = model.addJoint(j1, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([L1, 0, 0])), "j2")
    model.appendBodyToJoint(j2, pin.Inertia(M2, np.array([C2, 0, 0]), np.diag([0.01, I2, I2])),
                            pin.SE3.Identity())
    model.addJointFrame(j2)
    model.armature = np.array([A1, A2])
    return model


def hand_M(q):
    c2 = np.cos(q[1])
    m11 = I1 + I2 + M1 * C1**2 + M2 * (L1**2 + C2**2 + 2 * L1 * C2 * c2) + A1
    m12 = I2 + M2 * (C2**2 + L1 * C2 * c2)
    m22 = I2 + M2 * C2**2 + A2
    return np.array([[m11, m12], [m12, m22]])


def hand_g(q):
    """dV/dq with V = g (m1 z1 + m2 z2), z1 = -c1 sin q1, z2 = -(l1 sin q1 + c2 sin(q1 + q2))."""
    c1, c12 = np.cos(q[0]), np.cos(q[0] + q[1])
    return np.array([-G * (M1 * C1 * c1 + M2 * (L1 * c1 + C2 * c12)), -G * M2 * C2 * c12])


def hand_tip(q):
    return np.array([L1 * np.cos(q[0]) + L2 * np.cos(q[0] + q[1]), 0.0,
                     -L1 * np.sin(q[0]) - L2 * np.sin(q[0] + q[1])])


@pytest.fixture(scope="module")
def arm() -> Robot:
    tip = pin.SE3(np.eye(3), np.array([L2, 0, 0]))
    return Robot.from_model(two_link_model(), frames={"tip": ("j2", tip)}, tool_frame="tip")


def test_from_model_has_the_hand_derived_dynamics(arm):
    assert (arm.name, arm.nq, arm.nv, arm.tool_frame, arm.urdf_path) == (
        "two_link", 2, 2, "tip", None)
    rng = np.random.default_rng(0)
    for q in rng.uniform(-np.pi, np.pi, (20, 2)):
        np.testing.assert_allclose(arm.dynamics.mass_matrix(q), hand_M(q), rtol=0, atol=1e-12)
        np.testing.assert_allclose(arm.dynamics.gravity(q), hand_g(q), rtol=0, atol=1e-12)
        np.testing.assert_allclose(arm.dynamics.frame_placement(q, "tip").translation,
                                   hand_tip(q), rtol=0, atol=1e-12)


def test_the_observer_on_a_from_model_robot_reads_a_hand_derived_push(arm):
    """Held still at q with a 10 N push along +x at the tip: tau = g(q) - J^T f, and the
    residual settles at tau_ext = J^T f, J^T from the tip's position by hand."""
    q = np.array([0.3, -0.7])
    f = np.array([10.0, 0.0, 0.0])
    # d tip / dq (x and z rows; y is 0): columns for q1 and q2
    s1, s12 = np.sin(q[0]), np.sin(q[0] + q[1])
    c1, c12 = np.cos(q[0]), np.cos(q[0] + q[1])
    Jp = np.array([[-L1 * s1 - L2 * s12, -L2 * s12], [0, 0],
                   [-L1 * c1 - L2 * c12, -L2 * c12]])
    tau_ext = Jp.T @ f
    n = 2000
    t = np.arange(n) * 1e-3
    Q = np.tile(q, (n, 1))
    tau = np.tile(hand_g(q) - tau_ext, (n, 1))
    r = forceobs.estimate_residual(arm, JointLog(t, Q, np.zeros_like(Q), tau), gain=100.0,
                                   friction=None)
    np.testing.assert_allclose(r[-1], tau_ext, rtol=1e-6, atol=1e-9)
    est = forceobs.estimate_wrench(arm, Q[-1:], r[-1:], "tip")    # world axes at the tip
    np.testing.assert_allclose(est.values[-1], f, atol=1e-6)


def test_from_model_copies_and_leaves_the_users_model_alone():
    model = two_link_model()
    robot = Robot.from_model(model, frames={"tip": ("j2", np.eye(4))})
    assert not model.existFrame("tip") and robot.model.existFrame("tip")
    robot.model.inertias[1] = pin.Inertia.Zero()
    assert model.inertias[1].mass == M1


@pytest.mark.parametrize(("edit", "match"), [
    (lambda m: setattr(m.inertias[2], "mass", -1.0), "joint 'j2'.*mass -1"),
    (lambda m: m.inertias.__setitem__(1, pin.Inertia(1.0, np.zeros(3), np.diag([1.0, 0.1, 0.1]))),
     "joint 'j1'.*no rigid body"),
    (lambda m: m.inertias.__setitem__(1, pin.Inertia(1.0, np.array([np.nan, 0, 0]),
                                                     np.eye(3))), "centre of mass"),
    (lambda m: setattr(m, "armature", np.array([0.1, -0.2])), "armature.*-0.2"),
])
def test_from_model_refuses_a_body_no_urdf_load_would_take(edit, match):
    model = two_link_model()
    edit(model)
    with pytest.raises(RobotModelError, match=match):
        Robot.from_model(model)


def test_from_model_refuses_joint_kinds_a_urdf_does_not_give():
    model = two_link_model()
    j = model.addJoint(2, pin.JointModelSpherical(), pin.SE3.Identity(), "wrist")
    model.appendBodyToJoint(j, pin.Inertia(1.0, np.zeros(3), np.eye(3) * 0.01), pin.SE3.Identity())
    with pytest.raises(RobotModelError, match="'wrist' is a JointModelSpherical"):
        Robot.from_model(model)


def test_from_model_refuses_bad_frames_and_geometry():
    with pytest.raises(FrameNotFound):
        Robot.from_model(two_link_model(), tool_frame="tcp")
    with pytest.raises(FrameNotFound):
        Robot.from_model(two_link_model(), frames={"tcp": ("no_such_frame", np.eye(4))})
    with pytest.raises(InvalidParameter, match="pinocchio.Model"):
        Robot.from_model("two_link.urdf")               # type: ignore[arg-type]
    import coal

    geom = pin.GeometryModel()
    geom.addGeometryObject(pin.GeometryObject("ball", 5, pin.SE3.Identity(), coal.Sphere(0.05)))
    with pytest.raises(RobotModelError, match="'ball' hangs on joint 5"):
        Robot.from_model(two_link_model(), geom)


def test_from_model_keeps_the_geometry_it_is_given():
    import coal

    geom = pin.GeometryModel()
    geom.addGeometryObject(pin.GeometryObject("ball", 2, pin.SE3(np.eye(3), np.array([L2, 0, 0])),
                                              coal.Sphere(0.05)))
    robot = Robot.from_model(two_link_model(), geom)
    for r in (robot, robot.copy()):
        col = r.collision_model()
        assert [g.name for g in col.geometryObjects] == ["ball"]
        assert r.visual_model().ngeoms == 0
    col.geometryObjects[0].name = "changed"         # a copy: the robot's own stays
    assert robot.collision_model().geometryObjects[0].name == "ball"


@pytest.mark.parametrize("urdf", ["ulna7/ulna7.urdf", "ur10e/ur10e.urdf"])
def test_from_model_of_a_shipped_urdf_has_load_robots_dynamics(urdf):
    path = shipped_robots_dir() / urdf
    loaded = forceobs.load_robot(path, description=False)
    model = pin.buildModelFromUrdf(str(path))
    robot = Robot.from_model(model, loaded.collision_model(), name="mine")
    assert robot.tool_frame == loaded.tool_frame
    assert robot.collision_model().ngeoms == loaded.collision_model().ngeoms
    rng = np.random.default_rng(1)
    lo, hi = np.maximum(loaded.lower_limits, -np.pi), np.minimum(loaded.upper_limits, np.pi)
    for _ in range(10):
        q, v = rng.uniform(lo, hi), rng.normal(size=robot.nv)
        for fn in ("mass_matrix", "gravity"):
            np.testing.assert_allclose(getattr(robot.dynamics, fn)(q),
                                       getattr(loaded.dynamics, fn)(q), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(robot.dynamics.coriolis_transpose_v(q, v),
                                   loaded.dynamics.coriolis_transpose_v(q, v), atol=1e-12)
        np.testing.assert_allclose(robot.dynamics.frame_jacobian(q),
                                   loaded.dynamics.frame_jacobian(q), atol=1e-12)


def test_from_model_takes_a_friction_preset_by_name():
    panda = forceobs.load_robot("panda")
    robot = Robot.from_model(panda.model, name="panda", friction="panda-gaz2019")
    assert robot.friction is not None
    v = np.linspace(-1, 1, 7)
    truth = forceobs.load_friction("panda-gaz2019", panda)
    np.testing.assert_allclose(robot.friction.torque(v), truth.torque(v))


def test_from_model_of_example_robot_data_loaders():
    erd = pytest.importorskip("example_robot_data")
    w = erd.load("panda")
    robot = Robot.from_model(w.model, w.collision_model, w.visual_model)
    assert robot.nv == w.model.nv
    assert robot.collision_model().ngeoms == w.collision_model.ngeoms
    q = pin.neutral(w.model)
    np.testing.assert_allclose(robot.dynamics.gravity(q),
                               pin.computeGeneralizedGravity(w.model, w.model.createData(), q))
