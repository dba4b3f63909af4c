"""Robot description files: hand-computed inertias, by name = by path, errors that name the key."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import forceobs
from forceobs.identification.regressor import inertial_parameters
from forceobs.model.description import LinkInertia, RobotDescription, transform_parameters
from forceobs.model.robot import description_from_parameters
from forceobs.model.sources import shipped_robots_dir

G = 9.81

#: One revolute joint about the world y axis, link "arm" with a 1 kg point mass 0.2 m along x.
URDF = """<robot name="arm1">
  <link name="base"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="arm"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="50" velocity="2"/></joint>
  <link name="arm"><inertial><origin xyz="0.2 0 0"/><mass value="1"/>
    <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <joint name="flange_joint" type="fixed"><parent link="arm"/><child link="flange"/>
    <origin xyz="0.5 0 0"/></joint>
  <link name="flange"/>
</robot>
"""


@pytest.fixture
def arm(tmp_path):
    (tmp_path / "arm1.urdf").write_text(URDF)
    return tmp_path


def _write(folder, text, name="my_arm.toml"):
    path = folder / name
    path.write_text(text)
    return path


def test_identified_link_inertia_replaces_the_urdf_one(arm):
    """Link 3 kg, COM 0.3 m along x, inertia about the COM Iyy = 0.02: hand-computed g and M."""
    path = _write(arm, """urdf = "arm1.urdf"
tool_frame = "flange"
[armature]
shoulder = 0.5
[inertia]
reference = "com"
[inertia.links.arm]
mass = 3.0
com = [0.3, 0.0, 0.0]
inertia = [0.01, 0.0, 0.0, 0.02, 0.0, 0.03]
""")
    robot = forceobs.load_robot(path)
    q = np.zeros(1)                                   # arm horizontal along x
    g = pin.computeGeneralizedGravity(robot.model, robot.data, q)[0]
    # weight m g (down) at x = 0.3 m: its moment about the y axis is m g x
    assert abs(g) == pytest.approx(3.0 * G * 0.3, rel=1e-12)
    M = pin.crba(robot.model, robot.data, q)[0, 0]
    assert M == pytest.approx(0.02 + 3.0 * 0.3 ** 2 + 0.5, rel=1e-12)   # parallel axes + rotor
    # the same link given about the frame origin (first moment, inertia at the joint)
    same = _write(arm, """urdf = "arm1.urdf"
[inertia.links.arm]
mass = 3.0
first_moment = [0.9, 0.0, 0.0]
inertia = [0.01, 0.0, 0.0, 0.29, 0.0, 0.30]
""", "origin.toml")
    other = forceobs.load_robot(same)
    np.testing.assert_allclose(other.model.inertias[1].toDynamicParameters(),
                               robot.model.inertias[1].toDynamicParameters(), atol=1e-14)


def test_payload_adds_its_static_torque(arm):
    """A 2 kg payload 0.05 m past the flange (at 0.5 m): the static torque grows by 2 g 0.55."""
    bare = forceobs.load_robot(arm / "arm1.urdf", description=False)
    path = _write(arm, """urdf = "arm1.urdf"
[payload]
frame = "flange"
mass = 2.0
com = [0.05, 0.0, 0.0]
""")
    robot = forceobs.load_robot(path)
    q = np.zeros(1)
    g0 = pin.computeGeneralizedGravity(bare.model, bare.data, q)[0]
    g1 = pin.computeGeneralizedGravity(robot.model, robot.data, q)[0]
    assert abs(g0) == pytest.approx(1.0 * G * 0.2)
    assert abs(g1) - abs(g0) == pytest.approx(2.0 * G * 0.55, rel=1e-12)


def test_transform_parameters_matches_pinocchio():
    rng = np.random.default_rng(3)
    inertia = pin.Inertia.Random()
    X = pin.SE3.Random()
    np.testing.assert_allclose(
        transform_parameters(inertia.toDynamicParameters(), X.rotation, X.translation),
        X.act(inertia).toDynamicParameters(), atol=1e-12)
    li = LinkInertia.about_com(2.0, rng.normal(size=3), [0.1, 0.01, 0.0, 0.2, 0.0, 0.15])
    back = LinkInertia.from_dynamic_parameters(li.dynamic_parameters())
    np.testing.assert_allclose(back.inertia, li.inertia)
    assert li.is_physical()


@pytest.mark.parametrize("name, urdf", [("ulna7", "ulna7/ulna7.urdf"),
                                        ("ur10e", "ur10e/ur10e.urdf"),
                                        ("ulna7_flange", "flange_tool/ulna7_flange.urdf"),
                                        ("panda-nohand", "panda_nohand/panda_nohand.urdf")])
def test_a_robot_is_the_same_by_name_and_by_path(name, urdf):
    by_name = forceobs.load_robot(name)
    by_path = forceobs.load_robot(shipped_robots_dir() / urdf)
    by_file = forceobs.load_robot(by_name.description.path)
    for other in (by_path, by_file):
        assert other.name == by_name.name and other.tool_frame == by_name.tool_frame
        np.testing.assert_array_equal(inertial_parameters(other), inertial_parameters(by_name))
        np.testing.assert_array_equal(other.friction.Fc, by_name.friction.Fc)


def test_erd_urdf_path_is_the_named_robot(panda):
    same = forceobs.load_robot(panda.urdf_path)
    assert same.name == "panda" and same.nv == 7 and same.tool_frame == panda.tool_frame
    assert same.friction is not None


def test_ur10e_carries_the_published_values():
    """UR10E_parameters.txt: pi_drvs and pi_rgd of link 2 (upper arm), about its frame origin."""
    ur = forceobs.load_robot("ur10e")
    np.testing.assert_allclose(ur.model.armature, [0, 3.7434, 0, 0.0708, 0.2342, 0.4365])
    p = ur.model.inertias[2].toDynamicParameters()      # m, mc, Ixx Ixy Iyy Ixz Iyz Izz
    np.testing.assert_allclose(p[:4], [7.92588780427583, 0.0499515018125203,
                                       -0.275933516211432, 3.26326766895734], rtol=1e-12)
    np.testing.assert_allclose(p[[4, 6, 9]], [3.93252112150267, 3.72055571331379,
                                              1.90315714825294], rtol=1e-12)
    assert ur.tool_frame == "tool0" and ur.friction.F0[1] == pytest.approx(-0.7535, abs=1e-4)


def test_panda_nohand_has_gaz_masses_and_no_hand():
    p = forceobs.load_robot("panda-nohand")
    masses = [p.model.inertias[j].mass for j in range(1, 8)]
    np.testing.assert_allclose(masses, [4.970684, 0.646926, 3.228604, 3.587895, 1.225946,
                                        1.666555, 0.735522])
    assert "panda_hand" not in p.frame_names and p.tool_frame == "panda_link8"
    np.testing.assert_allclose(p.model.inertias[7].lever, [1.0517e-02, -4.252e-03, 6.1597e-02])


@pytest.mark.parametrize("text, key, close", [
    ('urdf = "arm1.urdf"\ntool_fram = "flange"\n', "tool_fram", "tool_frame"),
    ('urdf = "arm1.urdf"\n[armature]\nshoulde = 0.1\n', "armature.shoulde", "shoulder"),
    ('urdf = "arm1.urdf"\n[inertia.links.armm]\nmass = 1.0\ninertia = [0,0,0,0,0,0]\n',
     "inertia.links.armm", "arm"),
    ('urdf = "arm1.urdf"\n[locked]\nshoulderr = 0.0\n', "locked.shoulderr", "shoulder"),
    ('urdf = "arm1.urdf"\nfriction = "ulna8"\n', "friction", "ulna7"),
    ('urdf = "arm1.urdf"\n[inertia.links.arm]\nmas = 1.0\n', "inertia.links.arm.mas", "mass"),
])
def test_errors_name_file_key_value_and_close_names(arm, text, key, close):
    path = _write(arm, text)
    with pytest.raises(forceobs.DescriptionError) as exc:
        forceobs.load_robot(path)
    msg = str(exc.value)
    assert "my_arm.toml" in msg and key in msg and repr(close) in msg, msg
    assert exc.value.key == key


@pytest.mark.parametrize("text, key", [
    ('urdf = "arm1.urdf"\n[inertia.links.arm]\nmass = "heavy"\ninertia = [0,0,0,0,0,0]\n',
     "inertia.links.arm.mass"),
    ('urdf = "arm1.urdf"\n[armature]\nshoulder = -1.0\n', "armature.shoulder"),
    ('urdf = "arm1.urdf"\n[locked]\nshoulder = 5.0\n', "locked.shoulder"),
    ('urdf = "nothere.urdf"\n', "urdf"),
    ('urdf = "arm1.urdf"\n[payload]\nframe = "flange"\nmass = 1.0\ncom = [0, 0]\n',
     "payload.com"),
    ('urdf = "arm1.urdf"\ntool_frame = "flang"\n', "tool_frame"),
    # principal moments 1, 1, 3: 3 > 1 + 1 breaks the triangle inequality of a rigid body
    ('urdf = "arm1.urdf"\n[payload]\nframe = "flange"\nmass = 1.0\n'
     'inertia = [1, 0, 0, 1, 0, 3]\n', "payload.inertia"),
    ('urdf = "arm1.urdf"\n[payload]\nframe = "flange"\nmass = 1.0\n'
     'inertia = [-1, 0, 0, -1, 0, -1]\n', "payload.inertia"),
])
def test_bad_values_are_named(arm, text, key):
    path = _write(arm, text)
    with pytest.raises(forceobs.DescriptionError, match=key.replace(".", r"\.")):
        forceobs.load_robot(path)


@pytest.mark.parametrize("name", ["ur10e", "panda"])
def test_description_written_from_parameters_rebuilds_the_same_bodies(tmp_path, name):
    """Round trip through TOML of shifted parameters: every body and armature to 1e-12, also
    where fixed links (the Panda's hand, fingers locked) are merged into the last body."""
    robot = forceobs.load_robot(name)
    rng = np.random.default_rng(7)
    pi = inertial_parameters(robot)
    pi[:-robot.nv] *= 1.0 + 0.1 * rng.uniform(-1, 1, pi.size - robot.nv)
    pi[-robot.nv:] += 0.05
    desc = description_from_parameters(robot, pi, friction="panda" if name == "panda" else None,
                                       name="copy")
    path = tmp_path / "copy.toml"
    desc.save(path)
    back = forceobs.load_robot(path)
    np.testing.assert_allclose(inertial_parameters(back), pi, rtol=1e-12, atol=1e-12)
    assert back.tool_frame == robot.tool_frame and back.nv == robot.nv
    assert RobotDescription.load(path).links.keys() == desc.links.keys()


def test_armature_override_and_extra_lock():
    ur = forceobs.load_robot("ur10", armature={"shoulder_lift_joint": 3.74})
    assert ur.model.armature[1] == 3.74 and ur.model.armature.sum() == 3.74
    with pytest.raises(forceobs.InvalidParameter, match="shoulder_lift_join'?.*did you mean"):
        forceobs.load_robot("ur10", armature={"shoulder_lift_join": 1.0})
    z1 = forceobs.load_robot("ur5", extra_locked={"wrist_3_joint": 0.3})
    assert z1.nv == 5 and z1.locked_values["wrist_3_joint"] == 0.3


def test_package_dir_resolves_meshes_without_warning(tmp_path, recwarn):
    pkg = tmp_path / "pkgs" / "mypkg" / "meshes"
    pkg.mkdir(parents=True)
    (pkg / "box.stl").write_text("solid b\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\n"
                                 "vertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid b\n")
    urdf = tmp_path / "m.urdf"
    urdf.write_text(URDF.replace('<link name="arm">', '<link name="arm"><visual><geometry>'
                                 '<mesh filename="package://mypkg/meshes/box.stl"/></geometry>'
                                 '</visual>'))
    robot = forceobs.load_robot(urdf, package_dirs=[tmp_path / "pkgs"])
    assert not [w for w in recwarn if issubclass(w.category, forceobs.ForceobsWarning)]
    assert robot.visual_model().ngeoms == 1
    with pytest.raises(forceobs.InvalidParameter, match="not a folder"):
        forceobs.load_robot(urdf, package_dirs=[tmp_path / "nope"])


def test_fingerprint_follows_the_model_not_the_name():
    """Sweep caches are keyed by it: an armature or a lock changes it, the path does not."""
    from forceobs.sensitivity.sweep import SweepSettings, digest

    a = forceobs.load_robot("ulna7")
    assert forceobs.load_robot(shipped_robots_dir() / "ulna7" / "ulna7.urdf").fingerprint() == \
        a.fingerprint()
    b = forceobs.load_robot("ulna7", armature={"joint2": 0.5})
    c = forceobs.load_robot("ulna7", extra_locked={"joint7": 0.0})
    assert len({a.fingerprint(), b.fingerprint(), c.fingerprint()}) == 3
    keys = {digest(SweepSettings(robot="ulna7", robot_model=r.fingerprint()).sim_key("wipe1"))
            for r in (a, b)}
    assert len(keys) == 2


def test_fingerprint_follows_the_tool_frame_of_the_urdf(tmp_path):
    """A fixed joint becomes a frame, not a joint: moving the tool 5 cm changes the key."""
    import shutil

    src = shipped_robots_dir() / "ulna7"
    for name in ("ulna7.toml", "ulna7.urdf"):
        shutil.copy(src / name, tmp_path / name)
    a = forceobs.load_robot(tmp_path / "ulna7.toml")
    urdf = tmp_path / "ulna7.urdf"
    text = urdf.read_text()
    # the tool 5 cm further out, the payload (an inertia of the model) where it was
    edits = (('<child link="tool" />\n    <origin xyz="0 0 0.1"',
              '<child link="tool" />\n    <origin xyz="0 0 0.15"'),
             ('<child link="payload" />\n    <origin xyz="0 0 0"',
              '<child link="payload" />\n    <origin xyz="0 0 -0.05"'))
    for old, new in edits:
        assert old in text
        text = text.replace(old, new)
    urdf.write_text(text)
    b = forceobs.load_robot(tmp_path / "ulna7.toml")
    za, zb = (r.model.frames[r.frame_id()].placement.translation[2] for r in (a, b))
    assert zb == pytest.approx(za + 0.05, abs=1e-12)        # in the last joint's frame
    np.testing.assert_allclose(b.model.inertias[7].toDynamicParameters(),
                               a.model.inertias[7].toDynamicParameters(), atol=1e-12)
    assert a.fingerprint() != b.fingerprint()
