"""Cylindrical-pair rig models, simulation and CLI (``forceobs pair demo``, ``pair table``)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

import forceobs
from forceobs.cli import main
from forceobs.sensors.pair.model import PairGeometry, sensor_rotation
from forceobs.sim.rigs.pair import PairScenario, contact_forces, simulate
from forceobs.sim.rigs.pair_rig import mount_tool, rig_accelerations, stage_urdf, tool_urdf

GEO = PairGeometry()


def test_tool_urdf_frames():
    tool = forceobs.load_robot(tool_urdf())
    assert tool.nq == 0
    q = tool.neutral()
    sensor = tool.dynamics.frame_placement(q, "ft_sensor")
    far = tool.dynamics.frame_placement(q, "outer_far_edge")
    near = tool.dynamics.frame_placement(q, "outer_near_edge")
    # the sensor's F1 axis points back to the flange (-z of the flange)
    np.testing.assert_allclose(sensor.rotation[:, 0], [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(near.translation - sensor.translation, [0, 0, 0.287], atol=1e-12)
    np.testing.assert_allclose(far.translation - sensor.translation, [0, 0, 0.337], atol=1e-12)
    assert tool.model.inertias[0].mass == pytest.approx(9.513)
    stage = forceobs.load_robot(stage_urdf())
    assert stage.nq == 3


def test_mounted_tool_accelerations_from_models(ulna7):
    robot = mount_tool(ulna7)
    assert robot.tool_frame == "ft_sensor" and robot.nq == ulna7.nq
    q = np.array([0.1, 0.5, 0.0, 1.5, 0.0, 1.14, 0.2])
    # the tool frames ride on the flange: fixed offset in the flange's axes
    flange = robot.dynamics.frame_placement(q, "tool")
    com = robot.dynamics.frame_placement(q, "tool_com")
    np.testing.assert_allclose(flange.actInv(com).translation, [0, 0, 0.135], atol=1e-12)
    # acceleration of the centre of mass by finite differences of its position (independent)
    rng = np.random.default_rng(3)
    v, a = rng.normal(size=7) * 0.2, rng.normal(size=7) * 0.5
    h = 1e-4

    def pos(s):
        qs = pin.integrate(robot.model, q, v * s + 0.5 * a * s * s)
        return robot.dynamics.frame_placement(qs, "tool_com").translation

    fd = (pos(h) - 2 * pos(0.0) + pos(-h)) / h**2
    acc = rig_accelerations(robot, q[None], v[None], a[None])
    np.testing.assert_allclose(acc["tool"][0], fd, atol=1e-4)
    assert acc["sensor_rotation"].shape == (1, 3, 3)


def test_mounted_tool_dynamics_add_the_tool(ulna7):
    # independent: the tool adds m_tool g at its centre of mass to g(q) and J^T I J to M(q)
    robot = mount_tool(ulna7)
    q = np.array([0.1, 0.5, -0.3, 1.5, 0.2, 1.14, 0.2])
    np.testing.assert_allclose(robot.model.armature, ulna7.model.armature)
    assert pin.computeTotalMass(robot.model) == pytest.approx(
        pin.computeTotalMass(ulna7.model) + GEO.m)
    J = robot.dynamics.frame_jacobian(q, "tool_com", "local")
    dg = robot.dynamics.gravity(q) - ulna7.dynamics.gravity(q)
    np.testing.assert_allclose(dg, J[:3].T @ (GEO.m * 9.81 * robot.dynamics.frame_placement(
        q, "tool_com").rotation.T @ [0, 0, 1]), atol=1e-9)
    # inertia of the outer link about its centre of mass (pair_tool.urdf, axis along F1 = x)
    r_out = 0.015 + 0.008                          # bore + wall (robots/cylindrical_pair)
    axial, transverse = GEO.m * r_out**2 / 2, GEO.m * (3 * r_out**2 + 0.05**2) / 12 + 0.05
    inertia = pin.Inertia(GEO.m, np.zeros(3), np.diag([axial, transverse, transverse]))
    Rcs = robot.dynamics.frame_placement(q, "tool_com").rotation.T @ \
        robot.dynamics.frame_placement(q, "ft_sensor").rotation
    I6 = pin.SE3(Rcs, np.zeros(3)).act(inertia).matrix()
    dM = robot.dynamics.mass_matrix(q) - ulna7.dynamics.mass_matrix(q)
    np.testing.assert_allclose(dM, J.T @ I6 @ J, atol=1e-9)
    assert "tool_flange" in robot.frame_names      # the tool's root, renamed (ulna7 has 'flange')
    twice = mount_tool(robot, flange="outer_far_edge")   # every clash renamed until it is free
    assert {"tool_tool_flange", "tool_ft_sensor"} <= set(twice.frame_names)
    assert len(set(twice.frame_names)) == len(twice.frame_names)


def test_contact_model_states():
    d = GEO.clearance
    assert contact_forces(GEO, 0.0, 0.0, 2e5)[4] == "null"
    f_a, f_b, d_a, _, state = contact_forces(GEO, d + 1e-4, 0.0, 2e5)   # whole A wall
    assert state == "line" and f_a == pytest.approx(40.0) and d_a == pytest.approx(0.312)
    th = 0.5 * GEO.theta_max
    f_a, f_b, d_a, _, state = contact_forces(GEO, d + 1e-4 + GEO.l_t * np.sin(th), th, 2e5)
    assert state == "single" and f_a == pytest.approx(20.0) and d_a == GEO.l_t
    th = -1.3 * GEO.theta_max
    assert contact_forces(GEO, 0.337 * np.sin(th) + d + 1e-4, th, 2e5)[4] == "two_point"


def test_sensor_rotation_matches_arm_pose(ulna7):
    # the rotation the estimator levels with equals the arm's sensor placement after IK
    from forceobs.model.kinematics import solve_ik

    robot = mount_tool(ulna7)
    q0 = np.array([0.0, 0.5, 0.0, 1.5, 0.0, 1.14, 0.0])
    Rt = sensor_rotation(0.01, 0.4, 0.2)[0]
    p = robot.dynamics.frame_placement(q0, "ft_sensor").translation
    q = solve_ik(robot, robot.frame_id("ft_sensor"), p[None], Rt, q0)[0]
    np.testing.assert_allclose(robot.dynamics.frame_placement(q, "ft_sensor").rotation, Rt,
                               atol=1e-8)


def test_closed_loop_lowers_contact_forces():
    sc = PairScenario(phase_duration=0.5, seed=1)
    open_run = simulate(sc)
    closed = simulate(sc, closed_loop=True)
    acc = np.mean(open_run["state"] == open_run["est_state"])
    assert acc > 0.78   # 0.5 s phases: 30 % of each is the move to the next pose
    for k in (1, 2, 3):   # single, line, two-point phases
        sel = open_run["phase"] == k
        fo = np.mean(open_run["f_a"][sel] + open_run["f_b"][sel])
        fc = np.mean(closed["f_a"][sel] + closed["f_b"][sel])
        assert fc < 0.9 * fo


@pytest.mark.slow
def test_cli_demo(tmp_path):
    out = tmp_path / "demo"
    status = main(["pair", "demo", "--out", str(out), "--phase-duration", "0.4",
                   "--environment", "dynamic"])
    assert status == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["dynamic"]["accuracy"] > 0.7
    assert (out / "dynamic.png").stat().st_size > 10_000
    with np.load(out / "dynamic.npz", allow_pickle=False) as z:
        assert z["open_reading"].shape[1] == 6


def test_cli_errors(tmp_path, capsys):
    out = tmp_path / "bad"
    assert main(["pair", "demo", "--out", str(out), "--phase-duration", "0.1"]) == 2
    assert not out.exists()
    err = capsys.readouterr().err
    assert "phase-duration" in err and "Traceback" not in err
    assert main(["pair", "demo", "--environment", "moon"]) == 2
    for bad in (["--seed", "-1"], ["--phase-duration", "1e9"], ["--phase-duration", "nan"]):
        assert main(["pair", "demo", "--out", str(out), *bad]) == 2
        assert not out.exists()


def test_cli_table_subprocess():
    res = subprocess.run([sys.executable, "-m", "forceobs", "pair", "table"], capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert "0.287 and 0.337" in res.stdout
    assert "0.28632..0.28782" in res.stdout


def test_cli_estimate_roundtrip(tmp_path):
    from forceobs.sensors.pair.model import state_reading

    states = np.array(["null"] * 5 + ["single"] * 5 + ["line"] * 5 + ["two_point"] * 5)
    sense = np.where(np.arange(20) % 2 == 0, 1, -1)
    w = state_reading(states, sense, 60.0, theta=0.01 * (states != "line"), ratio=0.5,
                      line_position=0.4)
    rot = sensor_rotation(0.01 * sense * (states != "line"))
    log = tmp_path / "ft.npz"
    np.savez(log, reading=w, sensor_rotation=rot, t=np.arange(20) * 0.002)
    out = tmp_path / "est.npz"
    assert main(["pair", "estimate", str(log), "--out", str(out)]) == 0
    with np.load(out, allow_pickle=False) as z:
        assert list(z["state"]) == list(states)
        two = states == "two_point"
        np.testing.assert_array_equal(z["sense"][two], sense[two])
        # d_value: undefined without contact; the aligned line contact 0.4 l_w into the sleeve
        assert np.isnan(z["d_value"][states == "null"]).all()
        assert np.isfinite(z["d_value"][states != "null"]).all()
        np.testing.assert_allclose(z["d_value"][states == "line"], 0.287 + 0.4 * 0.05, atol=1e-9)
    np.savez(log, wrench=w)
    assert main(["pair", "estimate", str(log), "--out", str(tmp_path / "x.npz")]) == 2
    assert not (tmp_path / "x.npz").exists()


@pytest.mark.parametrize("arrays, column", [
    ({"reading": np.array([["a"] * 6])}, "reading"),          # not numeric
    ({"reading": np.zeros((0, 6))}, "reading"),               # no samples
    ({"reading": np.float64(1.0)}, "reading"),                # not (N, 6)
    ({"reading": np.zeros((5, 6)), "t": np.arange(3.0)}, "t"),  # t of another length
])
def test_cli_estimate_bad_logs(tmp_path, capsys, arrays, column):
    log, out = tmp_path / "bad.npz", tmp_path / "est.npz"
    np.savez(log, **arrays)
    assert main(["pair", "estimate", str(log), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"column {column!r}" in err and err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()


def test_lowering_and_a_limited_sensor_in_the_simulated_adjustment():
    from forceobs.sensors.pair.estimator import SENSOR_RANGES, PairEstimator

    down = simulate(PairScenario(phase_duration=0.5, speed=-0.0025, seed=2))
    raise_ = simulate(PairScenario(phase_duration=0.5, seed=2))
    acc = np.mean(down["est_state"] == down["state"])
    # lowering is classified as well as raising (the short phases' onsets cost both the same)
    assert acc > np.mean(raise_["est_state"] == raise_["state"]) - 0.01
    both = (down["state"] == down["est_state"]) & (down["state"] != "null")
    total = down["f_a"] + down["f_b"]
    assert np.median(np.abs(down["est_f_a"] + down["est_f_b"] - total)[both]) < 2.0
    # the paper's fixed upward friction on the same readings
    up = PairEstimator(environment="static").estimate(
        down["reading"], sensor_rotation=down["sensor_rotation"], ee_z_acc=down["ee_z_acc"])
    assert np.mean(up.state == down["state"]) < acc - 0.1
    # a Mini45 saturates on part of the run: exactly those samples are flagged
    sat = simulate(PairScenario(phase_duration=0.5, seed=2, sensor="mini45"))
    limit = 0.98 * np.asarray(SENSOR_RANGES["mini45"])
    clipped = (np.abs(sat["reading"]) >= limit).any(axis=1)
    assert 0.05 < clipped.mean() < 0.9
    assert np.array_equal(sat["est_state"] == "saturated", clipped)
    ok = ~clipped                 # elsewhere: the unlimited sensor's estimate, sample for sample
    assert np.array_equal(sat["est_state"][ok], raise_["est_state"][ok])
    with pytest.raises(forceobs.errors.InvalidParameter, match="sensor"):
        PairScenario(sensor="mini99")
    with pytest.raises(forceobs.errors.InvalidParameter, match="speed"):
        PairScenario(speed=0.0)


def test_a_speed_the_arm_cannot_follow_is_an_error_not_a_traceback():
    """1 m/s of sleeve travel: the simulated arm's pose error grows past 5 cm within 20 ms (was
    an OverflowError deep in the estimator)."""
    from forceobs.errors import InvalidParameter
    from forceobs.sim.rigs.pair import PairScenario, simulate

    with pytest.raises(InvalidParameter, match="does not follow"):
        simulate(PairScenario(environment="static", phase_duration=0.4, speed=1000.0))
