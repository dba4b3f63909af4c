"""identify --with-inertia writes only physical parameters (issues 23, 27): a two-link arm whose
dynamics are written here by hand, a URDF with wrong masses, and the description it writes."""

from __future__ import annotations

import contextlib
import io

import numpy as np
import pinocchio as pin
import pytest

import forceobs
from forceobs.cli import main
from forceobs.identification.physical import project_link
from forceobs.model.description import LinkInertia, RobotDescription

G = 9.81
L1 = 0.5
#: The true arm: masses (kg), COM distances along each link (m), inertias about the COM (kg m^2)
TRUE = dict(m1=2.0, c1=0.25, J1=0.02, m2=1.0, c2=0.2, J2=0.01)
ARMATURE = np.array([0.05, 0.0])               # kg m^2: joint 2 has no rotor inertia
FC, FV, F0 = np.array([1.0, 0.5]), np.array([0.8, 0.3]), np.array([0.1, -0.05])

#: Both joints about y, links along x, gravity -z; link 2's mass is 3 kg here, 1 kg in truth.
URDF = """<robot name="two">
  <link name="base"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="100" velocity="3"/></joint>
  <link name="l1"><inertial><origin xyz="0.25 0 0"/><mass value="2"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial></link>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="100" velocity="3"/></joint>
  <link name="l2"><inertial><origin xyz="0.2 0 0"/><mass value="3"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
</robot>
"""


def plant_torque(q, v, a):
    """Inverse dynamics of the true arm, by Lagrange (angles about +y: a positive q turns the
    link from +x towards -z), plus rotor inertia and Coulomb + viscous + offset friction."""
    m1, c1, J1, m2, c2, J2 = (TRUE[k] for k in ("m1", "c1", "J1", "m2", "c2", "J2"))
    cos2, sin2 = np.cos(q[:, 1]), np.sin(q[:, 1])
    M11 = m1 * c1**2 + J1 + m2 * (L1**2 + c2**2 + 2 * L1 * c2 * cos2) + J2
    M12 = m2 * (c2**2 + L1 * c2 * cos2) + J2
    M22 = np.full_like(cos2, m2 * c2**2 + J2)
    h = -m2 * L1 * c2 * sin2
    cor = np.column_stack([h * (2 * v[:, 0] * v[:, 1] + v[:, 1] ** 2), -h * v[:, 0] ** 2])
    grav = -G * np.column_stack([(m1 * c1 + m2 * L1) * np.cos(q[:, 0])
                                 + m2 * c2 * np.cos(q[:, 0] + q[:, 1]),
                                 m2 * c2 * np.cos(q[:, 0] + q[:, 1])])
    rigid = np.column_stack([M11 * a[:, 0] + M12 * a[:, 1], M12 * a[:, 0] + M22 * a[:, 1]])
    return rigid + cor + grav + ARMATURE * a + FC * np.sign(v) + FV * v + F0


def test_plant_matches_pinocchio_on_the_true_urdf(tmp_path):
    """The hand-written plant is the URDF with the true masses (checks the plant, not forceobs)."""
    true = URDF.replace('<mass value="3"/>', '<mass value="1"/>')
    model = pin.buildModelFromXML(true)
    model.armature = ARMATURE.copy()
    data = model.createData()
    rng = np.random.default_rng(1)
    q, v, a = (rng.uniform(-2, 2, (20, 2)) for _ in range(3))
    tau = plant_torque(q, v, a) - (FC * np.sign(v) + FV * v + F0)
    ref = np.array([pin.rnea(model, data, q[i], v[i], a[i]) for i in range(20)])
    np.testing.assert_allclose(tau, ref, atol=1e-12)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """identify --with-inertia --inertia-fit projection on 20 s of multi-sine motion of the
    true arm (torque noise 0.02 N m, seeded), starting from the URDF with link 2 three times
    too heavy."""
    return write_two(tmp_path_factory.mktemp("two"), "--inertia-fit", "projection")


def write_two(folder, *options):
    (folder / "two.urdf").write_text(URDF)
    t = np.arange(0.0, 20.0, 2e-3)
    w = 2 * np.pi * np.array([[0.3, 0.7, 1.1], [0.4, 0.9, 1.3]])
    amp = np.array([[0.9, 0.4, 0.2], [1.0, 0.5, 0.3]])
    q = np.stack([sum(amp[j, k] * np.sin(w[j, k] * t) for k in range(3)) for j in range(2)], 1)
    v = np.stack([sum(amp[j, k] * w[j, k] * np.cos(w[j, k] * t) for k in range(3))
                  for j in range(2)], 1)
    a = np.stack([sum(-amp[j, k] * w[j, k] ** 2 * np.sin(w[j, k] * t) for k in range(3))
                  for j in range(2)], 1)
    tau = plant_torque(q, v, a) + np.random.default_rng(0).normal(0, 0.02, q.shape)
    log = folder / "free.npz"
    forceobs.JointLog(t=t, q=q, v=v, tau=tau, joint_names=["j1", "j2"]).save(log)
    out = folder / "fr.json"
    with contextlib.redirect_stderr(io.StringIO()) as err:
        rc = main(["identify", str(log), "--robot", str(folder / "two.urdf"), "--with-inertia",
                   "--torque-hold", "linear", "--out", str(out), *options])
    return rc, folder, out, err.getvalue()


def test_with_inertia_writes_a_physical_description_that_loads(written, capsys):
    rc, folder, out, err = written
    assert rc == 0
    assert "2 of 2 links (l1, l2) came out of the fit not physically consistent" in err
    assert "its torques stay the fitted ones" in err
    path = folder / "fr.toml"
    desc = RobotDescription.load(path)                 # loads: armature >= 0 is checked
    assert all(a >= 0 for a in desc.armature.values())
    assert desc.links and all(li.is_physical() for li in desc.links.values())
    robot = forceobs.load_robot(path)
    assert np.all(robot.friction.Fc >= 0) and np.all(robot.friction.Fv >= 0)
    np.testing.assert_allclose(robot.friction.Fc, FC, atol=0.05)
    np.testing.assert_allclose(robot.friction.Fv, FV, atol=0.05)
    # the identified rigid-body torques are the true arm's (what the data can tell apart)
    rng = np.random.default_rng(0)
    q, v, a = (rng.uniform(-1.5, 1.5, (100, 2)) for _ in range(3))
    truth = plant_torque(q, v, a) - (FC * np.sign(v) + FV * v + F0)
    got = robot.dynamics.rnea_batch(q, v, a)
    nominal = forceobs.load_robot(folder / "two.urdf").dynamics.rnea_batch(q, v, a)
    err = np.sqrt(np.mean((got - truth) ** 2, axis=0))
    bad = np.sqrt(np.mean((nominal - truth) ** 2, axis=0))
    # 0.6e-3 and 0.3e-3 N m measured: the links were made physical without leaving the fit
    assert bad.min() > 0.5 and np.all(err < 0.006)
    rc = main(["observe", str(folder / "free.npz"), "--robot", str(path), "--out",
               str(folder / "est.npz")])
    assert rc == 0


def test_log_cholesky_fit_is_physical_and_keeps_the_torques(tmp_path):
    """The default --inertia-fit (log-Cholesky, IPOPT) on the same arm: every link physical,
    the identified torques the true arm's (1.0e-3 and 0.3e-3 N m RMS measured)."""
    rc, folder, out, err = write_two(tmp_path)
    assert rc == 0 and "every link a physical body by construction" in err
    path = folder / "fr.toml"
    desc = RobotDescription.load(path)
    assert desc.links and all(li.is_physical() for li in desc.links.values())
    assert all(a >= 0 for a in desc.armature.values())
    robot = forceobs.load_robot(path)
    assert np.all(robot.friction.Fc >= 0) and np.all(robot.friction.Fv >= 0)
    np.testing.assert_allclose(robot.friction.Fc, FC, atol=0.05)
    rng = np.random.default_rng(0)
    q, v, a = (rng.uniform(-1.5, 1.5, (100, 2)) for _ in range(3))
    truth = plant_torque(q, v, a) - (FC * np.sign(v) + FV * v + F0)
    e = np.sqrt(np.mean((robot.dynamics.rnea_batch(q, v, a) - truth) ** 2, axis=0))
    assert np.all(e < 0.01), e


def test_projection_gives_the_nearest_body_and_keeps_physical_ones():
    """A link with a negative inertia about its origin (hand-made) comes out physical; a
    physical one is returned as it is."""
    ok = LinkInertia.about_com(2.0, [0.1, 0.0, 0.0], [0.01, 0, 0, 0.02, 0, 0.02])
    assert project_link(ok) is ok
    bad = LinkInertia(1.0, np.array([0.3, 0.0, 0.0]), np.array([0.01, 0, 0, -0.2, 0, 0.05]))
    assert not bad.is_physical()
    fixed = project_link(bad)
    assert fixed.is_physical() and fixed.mass > 0
    # nearest: no other physical body is much closer in pseudo-inertia (spot check)
    from forceobs.identification.physical import pseudo_inertia

    d = np.linalg.norm(pseudo_inertia(fixed) - pseudo_inertia(bad))
    rng = np.random.default_rng(2)
    for _ in range(200):
        trial = LinkInertia.about_com(rng.uniform(0.1, 2), rng.normal(0, 0.3, 3),
                                      np.abs(rng.normal(0, 0.05, 6)) * [1, 0, 0, 1, 0, 1])
        if trial.is_physical():
            assert np.linalg.norm(pseudo_inertia(trial) - pseudo_inertia(bad)) >= d - 1e-9


#: One revolute joint about y; the link's torque depends only on Iyy (about the joint), m c_x
#: and m c_z: its mass and the other moments are free for a physical body.
ONE = """<robot name="one">
  <link name="base"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="arm"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="50" velocity="2"/></joint>
  <link name="arm"><inertial><origin xyz="0.2 0 0"/><mass value="1"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
</robot>
"""


def _one(tmp_path, inertia):
    from forceobs.identification.physical import physical_description

    (tmp_path / "one.urdf").write_text(ONE)
    robot = forceobs.load_robot(tmp_path / "one.urdf")
    link = LinkInertia(1.0, np.array([2.0, 0.0, 0.0]), np.array(inertia, float))
    desc = RobotDescription(name="one-id", urdf=str(tmp_path / "one.urdf"), links={"arm": link})
    rng = np.random.default_rng(4)
    q, v, a = (rng.uniform(-2, 2, (200, 1)) for _ in range(3))
    return desc, physical_description(robot, desc, q, v, a)


def test_an_unphysical_link_is_made_physical_without_changing_its_torques(tmp_path):
    """m c_x = 2 kg m with m = 1 kg and Iyy = 1 kg m^2: a body needs Iyy >= (m c_x)^2 / m, so
    m >= 4 kg (by hand); the mass is free, the torques (by Pinocchio) stay."""
    desc, res = _one(tmp_path, [0.01, 0, 0, 1.0, 0, 0.01])
    assert not desc.links["arm"].is_physical()
    new = res.description.links["arm"]
    assert res.kept_torques and res.unphysical == res.changed == ["arm"] and new.is_physical()
    assert new.mass >= 4.0 - 1e-9 and res.torque_rms.max() < 1e-9
    before, after = (pin.buildModelFromXML(ONE) for _ in range(2))
    for model, li in ((before, desc.links["arm"]), (after, new)):
        model.inertias[1] = pin.Inertia.FromDynamicParameters(li.dynamic_parameters())
    rng = np.random.default_rng(5)
    for _ in range(20):
        q, v, a = rng.uniform(-3, 3, (3, 1))
        np.testing.assert_allclose(pin.rnea(after, after.createData(), q, v, a),
                                   pin.rnea(before, before.createData(), q, v, a), atol=1e-9)


def test_a_link_no_body_explains_is_projected_and_said_so(tmp_path):
    """Iyy = -0.1 kg m^2 about the joint: no body has it (Iyy = int (x^2 + z^2) dm >= 0), so the
    torques cannot be kept; the link is projected and the result says so."""
    desc, res = _one(tmp_path, [0.01, 0, 0, -0.1, 0, 0.01])
    new = res.description.links["arm"]
    assert not res.kept_torques and new.is_physical() and res.torque_rms.max() > 0.01
