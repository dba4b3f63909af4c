"""``extends``: a description on top of a shipped robot (a payload, a tool, one more rotor)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import forceobs
from forceobs.errors import DescriptionError

PAYLOAD = """extends = "ur10e"
source = "the shipped ur10e with a 2.8 kg load at the flange"

[payload]
frame = "tool0"
mass = 2.8
com = [0.0, 0.0, 0.05]
"""


def test_a_payload_on_a_shipped_robot(tmp_path):
    base = forceobs.load_robot("ur10e")
    (tmp_path / "loaded.toml").write_text(PAYLOAD)
    arm = forceobs.load_robot(str(tmp_path / "loaded.toml"))
    assert arm.name == "loaded" and arm.tool_frame == "tool0"
    m = lambda r: sum(r.model.inertias[j].mass for j in range(1, r.model.njoints))  # noqa: E731
    assert m(arm) == pytest.approx(m(base) + 2.8, abs=1e-12)
    # the rest is the shipped robot's: rotor inertias, friction, identified links
    np.testing.assert_array_equal(arm.model.armature, base.model.armature)
    assert arm.friction.to_dict() == base.friction.to_dict()
    assert set(arm.description.links) == set(base.description.links)
    # the load's weight, by hand: m g times the lever about each joint axis (world frame)
    q = np.array([0.3, -1.2, 1.5, -1.9, -1.57, 0.4])
    data = base.model.createData()
    pin.framesForwardKinematics(base.model, data, q)
    tool = data.oMf[base.model.getFrameId("tool0")]
    com = tool.act(np.array([0.0, 0.0, 0.05]))
    weight = np.array([0.0, 0.0, -9.81 * 2.8])
    expected = []
    for j in range(1, base.model.njoints):
        axis = data.oMi[j].rotation[:, 1 if base.model.joints[j].shortname() == "JointModelRY"
                                    else 2]
        expected.append(-axis @ np.cross(com - data.oMi[j].translation, weight))
    g_arm = pin.computeGeneralizedGravity(arm.model, arm.model.createData(), q)
    g_base = pin.computeGeneralizedGravity(base.model, base.model.createData(), q)
    np.testing.assert_allclose(g_arm - g_base, expected, atol=1e-9)


def test_own_tables_add_to_the_extended_ones(tmp_path):
    (tmp_path / "a.toml").write_text('extends = "ur10e"\n[armature]\nelbow_joint = 1.5\n')
    arm = forceobs.load_robot(str(tmp_path / "a.toml"))
    base = forceobs.load_robot("ur10e")
    j = arm.model.joints[arm.model.getJointId("elbow_joint")].idx_v
    expected = np.array(base.model.armature)
    expected[j] = 1.5
    np.testing.assert_array_equal(arm.model.armature, expected)
    # a description extending a file next to it, and a tool frame of its own
    (tmp_path / "b.toml").write_text('extends = "a.toml"\ntool_frame = "wrist_3_link"\n')
    b = forceobs.load_robot(str(tmp_path / "b.toml"))
    assert b.tool_frame == "wrist_3_link"
    np.testing.assert_array_equal(b.model.armature, expected)


def test_bad_extends_is_named(tmp_path):
    (tmp_path / "self.toml").write_text('extends = "self.toml"\n')
    with pytest.raises(DescriptionError, match="extends itself"):
        forceobs.load_robot(str(tmp_path / "self.toml"))
    (tmp_path / "typo.toml").write_text('extends = "ur10"\nurdf = 3\n')
    with pytest.raises(DescriptionError, match="urdf"):
        forceobs.load_robot(str(tmp_path / "typo.toml"))
    (tmp_path / "none.toml").write_text('extends = "ur10f"\n')
    with pytest.raises(DescriptionError, match="ur10f.*did you mean"):
        forceobs.load_robot(str(tmp_path / "none.toml"))
