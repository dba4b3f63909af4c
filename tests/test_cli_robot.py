"""``forceobs robot``: what it prints is the URDF's and the published description's numbers."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import pytest

from forceobs.cli import main

#: UR10e rotor inertias published with the real logs (UR10E_parameters.txt, pi_drvs), kg m^2.
UR10E_ROTOR = [0.0, 3.7434, 0.0, 0.0708, 0.2342, 0.4365]
#: Its viscous / Coulomb friction, joint 1 and joint 6 (pi_frcn).
UR10E_FV_FC = {"shoulder_pan_joint": (21.26, 12.55), "wrist_3_joint": (3.026, 2.298)}


def _summary(capsys, *argv: str) -> dict:
    assert main(["robot", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_lists_the_robots_known_by_name(capsys):
    assert main(["robot"]) == 0
    out = capsys.readouterr().out
    for name in ("ulna7", "ur10e", "panda", "ur5"):
        assert name in out


def test_ur10e_joints_are_the_urdf_and_the_published_parameters(capsys, ur10e_data):
    s = _summary(capsys, "ur10e")
    # the URDF's limits, read here with ElementTree, not through Pinocchio
    root = ET.parse(ur10e_data / "ur10e.urdf").getroot()
    limits = {j.get("name"): j.find("limit") for j in root.iter("joint")
              if j.get("type") in ("revolute", "continuous")}
    assert [j["name"] for j in s["joints"]] == list(limits)
    for j in s["joints"]:
        lim = limits[j["name"]]
        assert j["lower"][0] == pytest.approx(float(lim.get("lower")), abs=1e-12)
        assert j["upper"][0] == pytest.approx(float(lim.get("upper")), abs=1e-12)
        assert j["effort_limit"][0] == pytest.approx(float(lim.get("effort")), abs=1e-12)
    assert [j["armature"][0] for j in s["joints"]] == pytest.approx(UR10E_ROTOR, abs=1e-9)
    for name, (fv, fc) in UR10E_FV_FC.items():
        fr = next(j for j in s["joints"] if j["name"] == name)["friction"]
        assert fr["Fv"] == pytest.approx(fv, rel=2e-3) and fr["Fc"] == pytest.approx(fc, rel=2e-3)
    assert s["tool_frame"] == "tool0"
    assert s["description"].endswith("ur10e.toml")


def test_links_without_collision_geometry_are_named(capsys, ur10e_data):
    moving = ["shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link", "wrist_2_link",
              "wrist_3_link"]
    bare = _summary(capsys, "ur10e")
    assert bare["links_without_collision"] == moving  # the shipped URDF's meshes are absent
    meshes = _summary(capsys, "ur10e", "--package-dir", str(ur10e_data))
    assert meshes["links_without_collision"] == []
    shapes = {lk["name"]: lk["collision"] for lk in meshes["links"]}
    assert all(shapes[n] == ["mesh"] for n in moving)
    assert shapes["ee_link"] == ["box"]
    # the text names them too
    assert main(["robot", "ur10e"]) == 0
    out = capsys.readouterr().out
    assert "no collision geometry on 6 moving link(s): " + ", ".join(moving) in out


def test_a_bare_urdf_carries_its_own_masses(capsys, ur10e_data):
    root = ET.parse(ur10e_data / "ur10e.urdf").getroot()
    masses = {lk.get("name"): float(lk.find("inertial/mass").get("value"))
              for lk in root.iter("link") if lk.find("inertial/mass") is not None}
    s = _summary(capsys, str(ur10e_data / "ur10e.urdf"))
    assert s["description"] is None and s["friction_source"] == "none"
    fixed = ("base_link", "base", "world")  # on the universe: not carried by a joint
    moving = sum(v for k, v in masses.items() if k not in fixed)
    assert s["total_mass"] == pytest.approx(moving, abs=1e-9)
    by_link = {lk["name"]: lk["mass"] for lk in s["links"]}
    assert by_link["upper_arm_link"] == pytest.approx(masses["upper_arm_link"], abs=1e-12)


def test_unknown_robot_is_one_line_and_exit_2(capsys):
    assert main(["robot", "no_such_arm"]) == 2
    err = capsys.readouterr().err
    assert "no_such_arm" in err and "ur10e" in err and "Traceback" not in err


def test_a_closed_pipe_is_no_traceback():
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-m", "forceobs", "robot", "ur10e"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()                    # the reader leaves before the first line (`| head`)
    err = proc.stderr.read().decode()
    proc.wait(timeout=120)
    assert "Traceback" not in err and "BrokenPipe" not in err
