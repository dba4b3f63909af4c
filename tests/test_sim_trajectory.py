"""Wiping task, IK (Alg. 1) and the joint reference, checked against forward kinematics."""

from __future__ import annotations

import numpy as np
import pytest

from forceobs.errors import ConvergenceError, InvalidParameter
from forceobs.sim import Table, WipingTask, builtin_task, default_table, min_jerk, plan_reference
from forceobs.sim.trajectory import press


def test_min_jerk_and_press_boundary_conditions():
    s, ds, dds = min_jerk(np.array([0.0, 0.5, 1.0]))
    np.testing.assert_allclose(s, [0, 0.5, 1])
    np.testing.assert_allclose(ds[[0, 2]], 0)
    np.testing.assert_allclose(dds, 0, atol=1e-12)
    u = np.linspace(0, 1, 20001)
    x, dx, ddx = press(u)
    assert x[0] == 0 and x[-1] == pytest.approx(1) and dx[0] == 0 and abs(dx[-1]) < 1e-12
    # the force k x^1.5 is the cubic smoothstep 3u^2 - 2u^3
    np.testing.assert_allclose(x ** 1.5, 3 * u ** 2 - 2 * u ** 3, atol=1e-12)
    h = u[1] - u[0]
    far = slice(200, -5)                       # dx ~ u^(1/3): finite differences need u > 0.01
    # truncation of the differences: measured 5.6e-7; 10x margin
    np.testing.assert_allclose(np.gradient(x, h)[far], dx[far], atol=1e-5)


def test_cartesian_reference_phases_and_derivatives():
    task = WipingTask(np.array([[-0.1, 0.0], [0.1, 0.05], [0.0, 0.1]]), height=0.08)
    t = np.arange(0, 5.0 + 1e-9, 1e-4)
    depth = 1e-3
    p, v, a, phase = task.cartesian(t, depth)
    assert list(np.unique(phase)) == [1, 2, 3, 4, 5]
    assert p[0, 2] == pytest.approx(0.08) and p[-1, 2] == pytest.approx(0.08)
    np.testing.assert_allclose(p[0, :2], [-0.1, 0.0])
    np.testing.assert_allclose(p[-1, :2], [0.0, 0.1])
    wipe = phase == 3
    np.testing.assert_allclose(p[wipe, 2], -depth)
    assert np.abs(v[[0, -1]]).max() == 0
    # velocities are the time derivative of positions (finite differences)
    np.testing.assert_allclose(np.gradient(p, 1e-4, axis=0)[2:-2], v[2:-2], atol=2e-4)
    # corner waypoint is passed at rest
    k = np.argmin(np.linalg.norm(p[:, :2] - [0.1, 0.05], axis=1) + (~wipe) * 9)
    assert np.linalg.norm(v[k]) < 1e-3


def test_bad_tasks_raise():
    with pytest.raises(InvalidParameter, match="waypoints"):
        WipingTask(np.array([[0.0, 0.0]]))
    with pytest.raises(InvalidParameter, match="durations"):
        WipingTask(np.array([[0, 0], [1, 0]]), durations=(1, 1, 1))
    with pytest.raises(InvalidParameter, match="wipe1"):
        builtin_task("wipe9")


@pytest.mark.parametrize("name", ["ulna7", "panda"])
def test_reference_follows_the_path(request, name):
    robot = request.getfixturevalue(name)
    table = default_table(robot)
    ref = plan_reference(robot, builtin_task("wipe2", robot), table, 10.0, 1e-3)
    pos, rot = robot.dynamics.frame_placement_batch(ref.q[::7])
    # spline of IK knots: measured 9.1e-7 (ulna7, panda; any kernel); 10x margin
    np.testing.assert_allclose(pos, ref.x[::7], atol=1e-5)
    np.testing.assert_allclose(rot[:, :, 2] @ table.normal, -1.0, atol=1e-6)  # tool down
    assert np.all(ref.q >= robot.lower_limits) and np.all(ref.q <= robot.upper_limits)
    # the spline's v and a are the derivatives of its q
    # (central differences: measured 3.2e-4; 10x margin)
    np.testing.assert_allclose(np.gradient(ref.q, 1e-3, axis=0)[1:-1], ref.v[1:-1], atol=4e-3)
    assert np.abs(ref.v[[0, -1]]).max() < 1e-9


def test_unreachable_table_gives_a_clear_error(ulna7):
    far = Table(origin=[2.0, 0.0, 0.3])
    with pytest.raises(ConvergenceError, match="move the table"):
        plan_reference(ulna7, builtin_task("wipe1"), far, 10.0, 1e-3)


def test_other_robots_get_a_reachable_table():
    import forceobs

    robot = forceobs.load_robot("ur5")
    table = default_table(robot)
    ref = plan_reference(robot, builtin_task("wipe1", robot), table, 10.0, 1e-3)
    pos, rot = robot.dynamics.frame_placement_batch(ref.q[::25])
    np.testing.assert_allclose(pos, ref.x[::25], atol=1e-6)
    np.testing.assert_allclose(rot[:, :, 2] @ table.normal, -1.0, atol=1e-6)
    corners = table.to_table(ref.x[ref.phase == 3])[:, :2]
    assert np.abs(corners).max() > 0.05                 # a real wipe, not a degenerate one


def test_an_edited_urdf_gets_its_own_table(tmp_path):
    """The automatic set-up is cached by the model's contents, not by its name and path: the
    same files edited in place (the forearm 10 cm longer) get the placement that a copy of the
    edited files at another path gets (issue 22)."""
    import shutil

    import forceobs
    from forceobs.model.sources import shipped_robots_dir
    from forceobs.sim.setup import robot_setup

    def copy(folder):
        folder.mkdir()
        shutil.copy(shipped_robots_dir() / "ulna7" / "ulna7.urdf", folder / "myarm.urdf")
        text = (shipped_robots_dir() / "ulna7" / "ulna7.toml").read_text()
        (folder / "myarm.toml").write_text(text.replace('"ulna7.urdf"', '"myarm.urdf"'))
        return folder / "myarm.toml"

    def lengthen(desc):
        urdf = desc.with_suffix(".urdf")
        text = urdf.read_text()
        old = '<child link="link4" />\n    <origin xyz="0 0 0.28"'
        assert old in text
        urdf.write_text(text.replace(old, '<child link="link4" />\n    <origin xyz="0 0 0.38"'))

    here = copy(tmp_path / "a")
    first = robot_setup(forceobs.load_robot(here))
    lengthen(here)
    edited = robot_setup(forceobs.load_robot(here))
    there = copy(tmp_path / "b")
    lengthen(there)
    fresh = robot_setup(forceobs.load_robot(there))
    assert edited == fresh and edited != first
