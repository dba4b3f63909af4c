"""The robot options at the command line: descriptions, --package-dir, --lock, --armature,
identify --with-inertia writing a description, simulate --posture/--table on other arms."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

import forceobs
from forceobs.cli import main
from forceobs.model.sources import erd_share_dir

ROBOT_COMMANDS = ("observe", "simulate", "identify", "excite", "view", "sweep")


@pytest.mark.parametrize("command", ROBOT_COMMANDS)
def test_every_robot_command_takes_the_robot_options(command, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    out = capsys.readouterr().out
    for opt in ("--robot", "--package-dir", "--lock", "--armature"):
        assert opt in out, (command, opt)


WRONG = """urdf = "{urdf}"
tool_frame = "tool"
friction = "ulna7"
[armature]
joint1 = 0.4
joint2 = 0.4
joint3 = 0.25
joint4 = 0.25
joint5 = 0.1
joint6 = 0.05
joint7 = 0.05
[inertia]
reference = "com"
[inertia.links.link3]
mass = 2.5
com = [0.0, 0.0, 0.14]
inertia = [0.02, 0.0, 0.0, 0.02, 0.0, 0.003]
"""


@pytest.fixture(scope="module")
def free_log(tmp_path_factory, ):
    """3 s of multi-sine free motion of the true ulna7 (RK4 simulation, exact model)."""
    from forceobs.sim import simulate_reference

    robot = forceobs.load_robot("ulna7")
    t = np.arange(0, 3.0, 1e-3)
    w = 2 * np.pi * np.array([[0.5, 0.9], [0.7, 1.3], [0.6, 1.1], [0.8, 1.7], [0.9, 1.5],
                              [1.1, 1.9], [1.2, 2.1]])
    amp = np.array([0.8, 0.6, 0.8, 0.7, 0.8, 0.7, 0.8])
    q = sum(amp[:, None] / (k + 1) * np.sin(w[:, k][None, :].T * t) for k in range(2)).T
    v = sum(amp[:, None] / (k + 1) * w[:, k:k + 1] * np.cos(w[:, k:k + 1] * t)
            for k in range(2)).T
    a = sum(-amp[:, None] / (k + 1) * w[:, k:k + 1] ** 2 * np.sin(w[:, k:k + 1] * t)
            for k in range(2)).T
    q = q + np.array([0, 0.3, 0, 0.8, 0, 0.4, 0])
    log = simulate_reference(robot, t, q, v, a, dt=1e-3, integrator="rk4", friction="ulna7")
    path = tmp_path_factory.mktemp("free") / "free.npz"
    log.save(path)
    return path


def test_identify_with_inertia_writes_a_description_observe_loads(free_log, tmp_path, capsys):
    """A wrong link-3 mass (2.5 kg, the truth 1.7 kg): the written description's rigid-body
    torques match the true robot's on random motion far better than the wrong model's, and the
    observer's free-motion residual on it is small."""
    wrong = tmp_path / "wrong.toml"
    from forceobs.model.sources import shipped_robots_dir

    wrong.write_text(WRONG.format(urdf=(shipped_robots_dir() / "ulna7" / "ulna7.urdf")
                                  .as_posix()))
    out = tmp_path / "fr.json"
    assert main(["identify", str(free_log), "--robot", str(wrong), "--with-inertia",
                 "--out", str(out)]) == 0
    err = capsys.readouterr().err
    desc = tmp_path / "fr.toml"
    assert desc.is_file() and f"--robot {desc}" in err
    ident = forceobs.load_robot(desc)
    true, bad = forceobs.load_robot("ulna7"), forceobs.load_robot(wrong)
    assert ident.friction is not None and ident.name == "fr"
    rng = np.random.default_rng(0)
    e_id, e_bad = [], []
    for _ in range(100):
        q, v, a = rng.uniform(-1.2, 1.2, 7), rng.uniform(-1, 1, 7), rng.uniform(-2, 2, 7)
        ref = pin.rnea(true.model, true.data, q, v, a).copy()
        e_id.append(pin.rnea(ident.model, ident.data, q, v, a) - ref)
        e_bad.append(pin.rnea(bad.model, bad.data, q, v, a) - ref)
    rms_id = np.sqrt(np.mean(np.square(e_id), axis=0))
    rms_bad = np.sqrt(np.mean(np.square(e_bad), axis=0))
    assert rms_bad[1] > 0.3                      # the wrong mass costs 0.3-0.7 N m at joint 2
    assert rms_id[1] < 0.05 * rms_bad[1]
    res = {}
    for key, robot in (("ident", desc), ("wrong", wrong)):
        est = tmp_path / f"est-{key}.npz"
        assert main(["observe", str(free_log), "--robot", str(robot), "--out", str(est)]) == 0
        with np.load(est) as d:
            res[key] = float(np.sqrt(np.mean(d["residual"][500:, 1] ** 2)))
            settings = json.loads(str(d["settings"]))
        assert settings["robot"] == str(robot.resolve())
    assert res["ident"] < 0.1 * res["wrong"]


def test_description_option_needs_with_inertia(free_log, tmp_path, capsys):
    assert main(["identify", str(free_log), "--robot", "ulna7", "--out", str(tmp_path / "f.json"),
                 "--description", str(tmp_path / "d.toml")]) == 2
    assert "--with-inertia" in capsys.readouterr().err


def test_cli_errors_name_the_joint(tmp_path, capsys):
    out = tmp_path / "x.npz"
    assert main(["simulate", "--robot", "ur5", "--lock", "wrist_3_jiont=0", "--out",
                 str(out)]) == 2
    err = capsys.readouterr().err
    assert "wrist_3_jiont" in err and "wrist_3_joint" in err and "Traceback" not in err
    assert main(["simulate", "--robot", "ulna7", "--posture", "0,1", "--out", str(out)]) == 2
    assert "needs one value per joint" in capsys.readouterr().err
    assert main(["observe", "x.npz", "--robot", "ur10", "--armature", "1,2", "--out",
                 str(out)]) == 2
    assert "one value per DoF (6)" in capsys.readouterr().err
    assert not out.exists()


def test_missing_meshes_warn_in_one_line_at_the_cli(tmp_path, capsys):
    urdf = tmp_path / "m.urdf"
    urdf.write_text("""<robot name="m"><link name="base"/>
      <joint name="j" type="revolute"><parent link="base"/><child link="l"/>
      <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <link name="l"><inertial><mass value="1"/>
        <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
      <visual><geometry><mesh filename="package://nopkg/meshes/arm.stl"/></geometry></visual>
      </link>
      <joint name="j2" type="revolute"><parent link="l"/><child link="l2"/><origin xyz="0.3 0 0"/>
      <axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <link name="l2"><inertial><mass value="1"/>
        <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link></robot>""")
    log = tmp_path / "log.csv"
    t = np.arange(0, 0.1, 1e-3)
    z = np.zeros((len(t), 6))
    np.savetxt(log, np.column_stack([t, z]), delimiter=",",
               header="t,q_0,q_1,v_0,v_1,tau_0,tau_1", comments="")
    assert main(["observe", str(log), "--robot", str(urdf), "--out", str(tmp_path / "e.npz")]
                ) == 0
    err = capsys.readouterr().err
    assert "forceobs: warning: m.urdf: 1 mesh file(s) not found" in err and "--package-dir" in err


@pytest.mark.skipif(erd_share_dir() is None, reason="example-robot-data not installed")
def test_simulate_kinova_on_a_table_the_user_places(tmp_path, capsys):
    """The Kinova stands straight up at mid-range (continuous joints: cos/sin kept unit); the
    automatic placement falls back to sampled tool-down postures, and a table the user places
    with --posture works as well."""
    out = tmp_path / "k.npz"
    assert main(["simulate", "--robot", "kinova", "--out", str(out), "--no-progress"]) == 0
    auto = forceobs.load_log(out)
    assert auto.wrench[auto.phase == 3, 2].mean() == pytest.approx(10.0, abs=0.2)
    table = tmp_path / "table.json"
    table.write_text(json.dumps({"origin": [0.551, 0.193, 0.34], "size": [0.4, 0.4]}))
    assert main(["simulate", "--robot", "kinova", "--table", str(table), "--posture",
                 "1.404,1.315,1.126,-0.447,1.258,-0.157", "--out", str(out),
                 "--no-progress"]) == 0
    log = forceobs.load_log(out)
    assert 0.5 < log.contact.mean() < 0.7
    assert log.wrench[log.phase == 3, 2].mean() == pytest.approx(10.0, abs=0.2)
    np.testing.assert_allclose(log.settings["table"]["origin"], [0.551, 0.193, 0.34])


@pytest.mark.skipif(erd_share_dir() is None, reason="example-robot-data not installed")
def test_simulate_a_talos_arm_with_its_gripper_locked(tmp_path, capsys):
    """No automatic table for this arm: the advice of the message (a --table below a pose the
    tool reaches, --posture of that pose, a position-only --trajectory) works."""
    urdf = erd_share_dir() / "robots" / "talos_data" / "robots" / "talos_left_arm.urdf"
    out = tmp_path / "t.npz"
    assert main(["simulate", "--robot", str(urdf), "--lock", "gripper_left_joint=0",
                 "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "--table FILE" in err and "--posture" in err
    assert '"orientation": null' in err and not out.exists()
    table = tmp_path / "table.json"
    table.write_text(json.dumps({"origin": [0.189, 0.44, 0.352], "size": [0.2, 0.2]}))
    traj = tmp_path / "wipe.json"
    traj.write_text(json.dumps({"waypoints": [[-0.05, -0.05], [0.05, 0.05]], "height": 0.05,
                                "orientation": None}))
    assert main(["simulate", "--robot", str(urdf), "--lock", "gripper_left_joint=0",
                 "--frame", "gripper_left_base_link", "--table", str(table), "--trajectory",
                 str(traj), "--posture", "1.715,0.910,-1.469,0.247,0.556,0.135",
                 "--out", str(out), "--no-progress"]) == 0
    log = forceobs.load_log(out)
    assert log.q.shape[1] == 6                     # the gripper is not a joint of the model
    assert log.wrench[log.phase == 3, 2].mean() == pytest.approx(10.0, abs=0.2)
    assert log.settings["robot_locked"] == {"gripper_left_joint": 0.0}
    page = tmp_path / "t.html"                     # the view rebuilds the same 6-joint model
    assert main(["view", str(out), "--html", str(page)]) == 0 and page.stat().st_size > 1000


def test_a_urdf_path_is_that_urdf_whatever_toml_lies_beside_it(free_log, tmp_path, capsys):
    """Issue 23: a description someone wrote beside a URDF (here one with a negative rotor
    inertia, as `identify --with-inertia` once wrote) never changes what the URDF path means;
    stderr says what the robot was loaded with."""
    from forceobs.model.sources import shipped_robots_dir

    urdf = tmp_path / "arm.urdf"
    urdf.write_text((shipped_robots_dir() / "ulna7" / "ulna7.urdf").read_text())
    (tmp_path / "fr_with-inertia.toml").write_text('urdf = "arm.urdf"\n[armature]\n'
                                                   'joint6 = -6.15e-07\n')
    (tmp_path / "arm.toml").write_text('urdf = "arm.urdf"\nfriction = "ulna7"\n[armature]\n'
                                       'joint2 = 0.4\n')
    robot = forceobs.load_robot(urdf)
    assert robot.description is None and robot.friction is None
    assert not np.any(robot.model.armature)              # the URDF has no rotor inertias
    named = forceobs.load_robot(tmp_path / "arm.toml")   # a description is used when named
    assert named.model.armature[1] == 0.4 and named.friction is not None
    capsys.readouterr()
    out = tmp_path / "est.npz"
    assert main(["observe", str(free_log), "--robot", str(urdf), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert f"robot {urdf}: the URDF alone" in err and out.is_file()
    shipped = shipped_robots_dir() / "ulna7" / "ulna7.urdf"
    assert main(["observe", str(free_log), "--robot", str(shipped), "--out",
                 str(tmp_path / "est2.npz")]) == 0
    err = capsys.readouterr().err
    assert "shipped description 'ulna7'" in err and "ulna7.toml" in err
