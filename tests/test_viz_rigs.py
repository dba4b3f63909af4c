"""Rig scenes: the Stewart legs join the attachment frames, pair/flange scenes load their URDFs."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import umsgpack

from forceobs.viz import View, rigs


def _commands(view):
    return [umsgpack.unpackb(c) for c in view.recorder.packed_commands()]


@pytest.mark.skipif(rigs.rig_urdf("stewart6/stewart6.urdf") is None, reason="no stewart6 URDF")
def test_stewart_legs_end_at_the_attachment_frames(tmp_path):
    view = View()
    q = np.array([0.004, -0.003, 0.01, 0.05, -0.04, 0.02])
    robot = rigs.show_stewart(view, q, contact_point=[0.0, 0.02, 0.2], force=[0.0, -5.0, -20.0])
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    cmds = {c["path"]: c for c in _commands(view) if c["type"] == "set_transform"}
    objs = {c["path"]: c for c in _commands(view) if c["type"] == "set_object"}
    for i, leg in enumerate("abcdef"):
        a = data.oMf[robot.frame_id(f"base_{leg}")].translation
        b = data.oMf[robot.frame_id(f"plate_{leg}")].translation
        T = np.array(cmds[f"/meshcat/rig/legs/l{i}"]["matrix"]).reshape(4, 4).T
        L = objs[f"/meshcat/rig/legs/l{i}"]["object"]["geometries"][0]["height"]
        np.testing.assert_allclose(T @ [0, -L / 2, 0, 1], [*a, 1], atol=1e-9)
        np.testing.assert_allclose(T @ [0, L / 2, 0, 1], [*b, 1], atol=1e-9)
    assert "/meshcat/rig/force/head" in objs
    view.save_html(tmp_path / "stewart.html")
    assert (tmp_path / "stewart.html").stat().st_size > 100_000


@pytest.mark.skipif(rigs.rig_urdf("cylindrical_pair/pair_stage.urdf") is None,
                    reason="no cylindrical pair URDF")
def test_pair_scene_colours_contacts_by_state():
    view = View()
    rigs.show_pair(view, contact_points=[[0.0, 0.0145, 0.05], [0.0, -0.0145, 0.0]], state="jammed")
    objs = [c for c in _commands(view) if c["type"] == "set_object"
            and c["path"].startswith("/meshcat/rig/contacts/")]
    assert len(objs) == 2
    assert all(o["object"]["materials"][0]["color"] == 0x7F0000 for o in objs)
    assert any(c["path"].startswith("/meshcat/rig/tool/visuals/") for c in _commands(view))


@pytest.mark.skipif(rigs.rig_urdf("flange_tool/flange_tool.urdf") is None, reason="no flange URDF")
def test_flange_scene_has_contact_and_force():
    view = View()
    robot = rigs.show_flange_tool(view, force=[0.0, 0.0, -30.0])
    paths = {c["path"] for c in _commands(view)}
    assert "/meshcat/rig/force/shaft" in paths and "/meshcat/rig/contact/p0" in paths
    assert robot.tool_frame == "tcp"
    # by hand from robots/flange_tool/make_urdf.py at q = 0: sensor 0.08 m below the flange
    # (x is the main axis), pin tip d = (-0.25, 0, 0.35) m further
    tcp = np.array([-0.08 - 0.25, 0.0, 0.35])
    T = {c["path"]: np.array(c["matrix"]).reshape(4, 4).T for c in _commands(view)
         if c["type"] == "set_transform"}
    np.testing.assert_allclose(T["/meshcat/rig/contact/p0"][:3, 3], tcp, atol=1e-12)
    # 30 N with a 0.1 m arrow target: legend step 50 N per 0.1 m, so a 0.06 m arrow down -z
    head = T["/meshcat/rig/force/head"]
    tip = T["/meshcat/rig/force"] @ head @ [0, 0.5, 0, 1]      # top of the unit cone
    np.testing.assert_allclose(T["/meshcat/rig/force"][:3, 3], tcp, atol=1e-12)
    np.testing.assert_allclose(tip[:3], tcp + [0, 0, -0.06], atol=1e-12)
