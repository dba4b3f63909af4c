"""Robot loading: registry names, shipped URDFs, and the errors users see."""

from __future__ import annotations

import numpy as np
import pytest
import yourdfpy

import forceobs
from forceobs.model.robot import ROBOTS
from forceobs.model.sources import shipped_robots_dir


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_every_registry_name_loads_with_its_tool_frame(name):
    robot = forceobs.load_robot(name)
    assert robot.nv >= 2
    fid = robot.frame_id()
    assert robot.model.frames[fid].name == ROBOTS[name].tool_frame
    assert robot.description is ROBOTS[name]


def test_required_names_exist():
    for name in ("panda", "ur5", "ur10", "kinova", "z1", "xarm7", "so101", "double_pendulum",
                 "ulna7", "ur10e", "panda-nohand"):
        assert name in forceobs.available_robots()


def test_panda_fingers_are_locked(panda):
    assert panda.nv == 7 and "panda_finger_joint1" not in panda.joint_names


@pytest.mark.parametrize("urdf", sorted(shipped_robots_dir().rglob("*.urdf")), ids=lambda p: p.name)
def test_shipped_urdfs_are_valid(urdf):
    model = yourdfpy.URDF.load(str(urdf), build_scene_graph=False, load_meshes=False)
    assert model.validate()


def test_ulna7_matches_the_thesis_figures(ulna7):
    """9 kg arm with a 1 kg payload; A = 620 mm, C = 280 mm, B = 150 mm (thesis fig. 3.1)."""
    masses = [ulna7.model.inertias[j].mass for j in range(1, ulna7.model.njoints)]
    assert sum(masses) == pytest.approx(10.0)  # 9 kg arm + 1 kg payload on the last body
    q = ulna7.neutral()
    shoulder = ulna7.dynamics.frame_placement(q, "link2").translation
    elbow = ulna7.dynamics.frame_placement(q, "link4").translation
    wrist = ulna7.dynamics.frame_placement(q, "link6").translation
    tool = ulna7.dynamics.frame_placement(q, "tool").translation
    assert shoulder[2] == pytest.approx(0.620)
    assert np.linalg.norm(elbow - shoulder) == pytest.approx(0.280)
    assert np.linalg.norm(wrist - elbow) == pytest.approx(0.280)
    assert np.linalg.norm(tool - wrist) == pytest.approx(0.150)
    assert ulna7.friction is not None and np.allclose(ulna7.friction.Fc, 3.0)


def test_unknown_robot_lists_names():
    with pytest.raises(forceobs.UnknownRobot) as exc:
        forceobs.load_robot("pandda")
    assert "panda" in str(exc.value) and "ulna7" in str(exc.value)


def test_missing_urdf_path(tmp_path):
    with pytest.raises(forceobs.RobotModelError, match="no such file"):
        forceobs.load_robot(tmp_path / "nothere.urdf")


def test_broken_urdf_names_the_file(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(forceobs.RobotModelError, match="bad.urdf"):
        forceobs.load_robot(bad)


def test_missing_mesh_loads_for_dynamics_with_one_warning(tmp_path):
    urdf = tmp_path / "mesh.urdf"
    urdf.write_text("""<robot name="m"><link name="base"/>
      <joint name="j" type="revolute"><parent link="base"/><child link="l"/>
      <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <link name="l"><inertial><mass value="1"/>
        <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
      <visual><geometry><mesh filename="package://nopkg/meshes/arm.stl"/></geometry></visual>
      <visual><geometry><box size="0.1 0.1 0.1"/></geometry></visual></link>
    </robot>""")
    with pytest.warns(forceobs.ForceobsWarning, match="arm.stl") as rec:
        robot = forceobs.load_robot(urdf)
    assert len([w for w in rec if issubclass(w.category, forceobs.ForceobsWarning)]) == 1
    assert robot.nv == 1 and robot.model.inertias[1].mass == pytest.approx(1.0)
    assert robot.visual_model().ngeoms == 1          # the box; the missing mesh is left out


def test_urdf_path_loads_and_guesses_tool_frame(tmp_path):
    robot = forceobs.load_robot(shipped_robots_dir() / "ulna7" / "ulna7.urdf",
                                description=False)
    assert robot.nv == 7 and robot.tool_frame is not None and robot.description is None
    assert not robot.model.armature.any() and robot.friction is None


def test_unknown_frame_suggests_close_names(ulna7):
    with pytest.raises(forceobs.FrameNotFound) as exc:
        ulna7.frame_id("tol")
    assert "tool" in exc.value.close
    with pytest.raises(forceobs.FrameNotFound):
        forceobs.load_robot("ulna7", tool_frame="nope")


def test_visual_model_resolves_example_robot_data_meshes(panda):
    geom = panda.visual_model()
    assert geom.ngeoms > 5


def test_broken_urdf_is_one_line_with_urdfdoms_reason(tmp_path):
    import subprocess
    import sys

    urdf = tmp_path / "nolimits.urdf"
    urdf.write_text('<robot name="x"><link name="a"/><link name="b"/><joint name="j" '
                    'type="revolute"><parent link="a"/><child link="b"/></joint></robot>')
    log = tmp_path / "run.npz"
    forceobs.JointLog(np.arange(3.0), np.zeros((3, 1)), np.zeros((3, 1)),
                      np.zeros((3, 1))).save(log)
    proc = subprocess.run([sys.executable, "-m", "forceobs", "observe", str(log), "--robot",
                           str(urdf), "--out", str(tmp_path / "e.npz")], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2
    # urdfdom's own "Error: ... at line N in joint.cpp" lines no longer precede ours
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("forceobs: error:")
    assert "nolimits.urdf" in proc.stderr and "does not specify limits" in proc.stderr


def _arm_urdf(inertial: str) -> str:
    """A one-joint arm whose moving link ``b`` has the given ``<inertial>`` body."""
    return ('<robot name="x"><link name="a"/><link name="b"><inertial>' + inertial +
            '</inertial></link><link name="tip"/>'
            '<joint name="j" type="revolute"><parent link="a"/><child link="b"/>'
            '<axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="2"/></joint>'
            '<joint name="t" type="fixed"><parent link="b"/><child link="tip"/>'
            '<origin xyz="0.5 0 0"/></joint></robot>')


GOOD_INERTIA = '<inertia ixx="0.02" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.04"/>'


@pytest.mark.parametrize("inertial,words", [
    ('<mass value="heavy"/>' + GOOD_INERTIA, ["'b'", "'heavy'", "not a finite number"]),
    ('<mass value="nan"/>' + GOOD_INERTIA, ["'b'", "'nan'"]),
    ('<mass value="-2"/>' + GOOD_INERTIA, ["'b'", "'-2'", "negative"]),
    ('<mass value="2"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="inf" iyz="0" izz="0.04"/>',
     ["'b'", "iyy", "'inf'"]),
    # principal moments 0.01, 0.01, 0.05: 0.05 > 0.01 + 0.01
    ('<mass value="2"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.05"/>',
     ["'b'", "izz=0.05", "sum of the other two"]),
    # eigenvalues 0.03 +- 0.05: one negative
    ('<mass value="2"/><inertia ixx="0.03" ixy="0.05" ixz="0" iyy="0.03" iyz="0" izz="0.04"/>',
     ["'b'", "ixy=0.05", "-0.02"]),
    ('<origin xyz="0 0 x"/><mass value="2"/>' + GOOD_INERTIA, ["'b'", "xyz", "'0 0 x'"]),
])
def test_a_bad_urdf_inertial_is_refused_naming_the_link(tmp_path, capfd, inertial, words):
    """urdfdom drops an <inertial> it cannot parse (the link weighs nothing) or takes an
    impossible one as given: refused before Pinocchio reads the file (issue 22)."""
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(_arm_urdf(inertial))
    with pytest.raises(forceobs.RobotModelError) as exc:
        forceobs.load_robot(urdf, description=False)
    for w in words:
        assert w in str(exc.value)
    assert "Error:" not in capfd.readouterr().err


def test_a_good_urdf_inertial_loads_its_numbers(tmp_path):
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(_arm_urdf('<origin xyz="0.25 0 0"/><mass value="2.5e0"/>' + GOOD_INERTIA))
    robot = forceobs.load_robot(urdf, description=False)
    inertia = robot.model.inertias[1]
    assert inertia.mass == pytest.approx(2.5) and inertia.lever[0] == pytest.approx(0.25)
    assert inertia.inertia[2, 2] == pytest.approx(0.04)      # about the COM


def test_an_impossible_urdf_inertia_replaced_by_the_description_loads(tmp_path):
    """The way out the message names: the link's identified inertia in a description."""
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(_arm_urdf('<mass value="2"/><inertia ixx="0.01" ixy="0" ixz="0" '
                              'iyy="0.01" iyz="0" izz="0.05"/>'))
    (tmp_path / "arm.toml").write_text(
        'urdf = "arm.urdf"\ntool_frame = "tip"\n[inertia]\nreference = "com"\n'
        '[inertia.links.b]\nmass = 3.0\ncom = [0.1, 0.0, 0.0]\n'
        'inertia = [0.02, 0.0, 0.0, 0.03, 0.0, 0.04]\n')
    robot = forceobs.load_robot(tmp_path / "arm.toml")
    assert robot.model.inertias[1].mass == pytest.approx(3.0)
    assert robot.model.inertias[1].lever[0] == pytest.approx(0.1)


def test_a_bad_urdf_mass_is_one_line_from_the_cli(tmp_path):
    import subprocess
    import sys

    urdf = tmp_path / "arm.urdf"
    urdf.write_text(_arm_urdf('<mass value="heavy"/>' + GOOD_INERTIA))
    log = tmp_path / "run.npz"
    forceobs.JointLog(np.arange(3.0), np.zeros((3, 1)), np.zeros((3, 1)),
                      np.zeros((3, 1))).save(log)
    proc = subprocess.run([sys.executable, "-m", "forceobs", "observe", str(log), "--robot",
                           str(urdf), "--frame", "tip", "--out", str(tmp_path / "e.npz")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and not (tmp_path / "e.npz").exists()
    assert proc.stderr.count("\n") == 1 and "link 'b'" in proc.stderr
    assert "'heavy'" in proc.stderr


def test_a_part_urdfdom_skips_is_refused_with_its_reason(tmp_path, capfd):
    """urdfdom drops a <visual> whose origin does not parse and loads the rest: refused, its
    reason in our one line, none of its raw "Error:" lines on stderr."""
    urdf = tmp_path / "arm.urdf"
    text = _arm_urdf('<mass value="2"/>' + GOOD_INERTIA).replace(
        "</inertial>", '</inertial><visual><origin xyz="q 0 0"/><geometry><box size="0.1 0.1 '
        '0.1"/></geometry></visual>')
    urdf.write_text(text)
    with pytest.raises(forceobs.RobotModelError, match=r"skipped.*\[q\]"):
        forceobs.load_robot(urdf, description=False)
    assert "Error:" not in capfd.readouterr().err
