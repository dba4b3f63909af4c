"""Joint friction: the convention tau_f = Fc sign(v) + Fv v (+ F0), files and presets."""

from __future__ import annotations

import json

import numpy as np
import pytest

import forceobs
from forceobs.friction.law import CoulombViscous
from forceobs.friction.presets import load_friction


def test_coulomb_viscous_by_hand():
    f = CoulombViscous(["a", "b"], [3.0, 1.0], [2.0, 0.5], [0.1, -0.2])
    v = np.array([[0.5, -2.0], [0.0, 1.0]])
    expected = np.array([[3 + 1.0 + 0.1, -1 - 1.0 - 0.2], [0.1, 1 + 0.5 - 0.2]])
    assert np.allclose(f.torque(v), expected)


def test_smooth_sign_is_tanh():
    f = CoulombViscous(["a"], 3.0, 0.0, velocity_scale=0.01)
    assert f.torque(np.array([0.01]))[0] == pytest.approx(3 * np.tanh(1.0))
    assert f.torque(np.array([1.0]))[0] == pytest.approx(3.0, rel=1e-12)


def test_one_law_for_the_tanh_shapes():
    """CoulombViscous with a scale and TanhFriction with the same vs per joint are one law; a
    per-joint scale of 0 is that joint's exact sign (by hand: 2 tanh(1) + 0.5 * 0.02 + 0.1)."""
    from forceobs.friction.law import coulomb_viscous_law, smooth_sign
    from forceobs.friction.models import TanhFriction

    v = np.array([[0.02, -0.5], [0.0, 3e-4]])
    cv = CoulombViscous(["a", "b"], [2.0, 1.0], [0.5, 0.25], [0.1, 0.0], velocity_scale=0.02)
    th = TanhFriction(["a", "b"], [2.0, 1.0], [0.5, 0.25], [0.02, 0.02], [0.1, 0.0])
    assert np.array_equal(cv.torque(v), th.torque(v))
    assert cv.torque(v)[0, 0] == pytest.approx(2 * np.tanh(1.0) + 0.01 + 0.1, rel=1e-15)
    assert smooth_sign(v, np.array([0.0, 1e-3])).tolist() == [
        [1.0, np.tanh(-500.0)], [0.0, np.tanh(0.3)]]
    assert np.array_equal(cv.dissipative()(v), cv.torque(v) - cv.F0)
    assert coulomb_viscous_law(-1.0, 2.0, 0.5) == -2.5


def test_the_regressor_of_the_law():
    from forceobs.friction.law import coulomb_viscous_columns

    v = np.array([[0.5, -2.0], [0.0, 1.0], [-0.1, 0.0]])
    A = coulomb_viscous_columns(v[:, 0], 0.0)
    assert A.tolist() == [[1.0, 0.5, 1.0], [0.0, 0.0, 1.0], [-1.0, -0.1, 1.0]]
    B = coulomb_viscous_columns(v, 0.0, offset=False)                 # (N, nv, nv * 2)
    assert B.shape == (3, 2, 4)
    assert B[0].tolist() == [[1.0, 0.5, 0.0, 0.0], [0.0, 0.0, -1.0, -2.0]]
    f = CoulombViscous(["a", "b"], [3.0, 1.0], [2.0, 0.5], [0.1, -0.2], velocity_scale=0.3)
    theta = np.array([3.0, 2.0, 0.1, 1.0, 0.5, -0.2])
    assert np.allclose(coulomb_viscous_columns(v, 0.3) @ theta, f.torque(v), rtol=0,
                       atol=1e-14)


def test_json_round_trip_by_joint_name(tmp_path, ulna7):
    f = CoulombViscous(ulna7.dof_names, np.arange(7.0), 2 * np.arange(7.0), velocity_scale=0.02)
    path = tmp_path / "fr.json"
    f.save(path)
    data = json.loads(path.read_text())
    assert data["joints"]["joint3"] == {"Fc": 2.0, "Fv": 4.0, "F0": 0.0}
    # reorder the file's joints: loading still follows the robot's order
    data["joints"] = dict(reversed(list(data["joints"].items())))
    path.write_text(json.dumps(data))
    g = load_friction(path, ulna7)
    assert np.allclose(g.Fc, f.Fc) and np.allclose(g.Fv, f.Fv) and g.velocity_scale == 0.02


def test_thesis_preset(ulna7):
    f = load_friction("ulna7", ulna7)
    assert np.allclose(f.Fc, 3.0) and np.allclose(f.Fv, 3.0) and f.velocity_scale == 0.01
    assert load_friction("ulna7-exact", ulna7).velocity_scale == 0.0


def test_bad_friction_inputs(tmp_path, ulna7):
    with pytest.raises(forceobs.InvalidParameter, match="preset"):
        load_friction("no-such-preset", ulna7)
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(forceobs.ForceobsError, match="not valid JSON"):
        load_friction(bad, ulna7)
    partial = tmp_path / "partial.json"
    partial.write_text(json.dumps({"kind": "coulomb-viscous", "joints": {"joint1": {"Fc": 1}}}))
    with pytest.raises(forceobs.ForceobsError, match="joint2"):
        load_friction(partial, ulna7)
    with pytest.raises(forceobs.InvalidParameter, match="Fc"):
        CoulombViscous(["a", "b"], [1.0, 2.0, 3.0], 0.0)


def _file(tmp_path, joint7, top=None, kind="coulomb-viscous"):
    joints = {f"joint{i}": {"Fc": 1.0, "Fv": 0.5} for i in range(1, 7)}
    joints["joint7"] = joint7
    path = tmp_path / "friction.json"
    path.write_text(json.dumps({"kind": kind, **(top or {}), "joints": joints}))
    return path


@pytest.mark.parametrize("joint7, top, kind, words", [
    ({"Fc": "abc"}, None, "coulomb-viscous", ("joint 'joint7'", "'Fc'", "'abc'", "not a number")),
    ([1.0, 2.0], None, "coulomb-viscous", ("joint 'joint7'", "list", "object")),
    ({"Fc": 1.0}, {"velocity_scale": "x"}, "coulomb-viscous", ("'velocity_scale'", "'x'")),
    ({"Fc": 1.0}, {"velocity_scale": -0.1}, "coulomb-viscous", ("'velocity_scale'", ">= 0")),
    ({"Fc": -1.0}, None, "coulomb-viscous", ("joint 'joint7'", "'Fc'", "< 0")),
    ({"Fc": 1.0, "Fv": -0.2}, None, "coulomb-viscous", ("joint 'joint7'", "'Fv'", "< 0")),
    ({"Fc": 1.0, "fv": 0.3}, None, "coulomb-viscous", ("joint 'joint7'", "'fv'", "'Fv'")),
    ({"Fc": 1.0}, {"velocity_scal": 0.1}, "coulomb-viscous", ("'velocity_scal'",
                                                              "'velocity_scale'")),
    ({"Fc": None}, None, "coulomb-viscous", ("joint 'joint7'", "'Fc'", "None")),
    ({"Fc": True}, None, "coulomb-viscous", ("joint 'joint7'", "'Fc'", "True")),
    ({"Fc": 1.0, "Fv": 1.0, "vs": "slow"}, None, "tanh", ("joint 'joint7'", "'vs'")),
    ({"Fc": -2.0, "Fs": 3.0}, None, "stribeck", ("joint 'joint7'", "'Fc'", "< 0")),
    ({"phi1": 1.0, "phi2": 1.0, "phi4": 0.0}, None, "gaz", ("'phi4'", "'phi3'")),
])
def test_friction_file_errors_name_file_joint_and_key(tmp_path, ulna7, joint7, top, kind, words):
    if kind == "gaz":
        path = tmp_path / "friction.json"
        joints = {f"joint{i}": {"phi1": 1.0, "phi2": 1.0, "phi3": 0.0} for i in range(1, 7)}
        joints["joint7"] = joint7
        path.write_text(json.dumps({"kind": kind, "joints": joints}))
    elif kind == "stribeck":
        path = tmp_path / "friction.json"
        joints = {f"joint{i}": {"Fc": 1.0, "Fs": 1.5} for i in range(1, 7)}
        joints["joint7"] = joint7
        path.write_text(json.dumps({"kind": kind, "joints": joints}))
    else:
        path = _file(tmp_path, joint7, top, kind)
    with pytest.raises(forceobs.ForceobsError) as exc:
        load_friction(path, ulna7)
    msg = str(exc.value)
    assert type(exc.value) is not ValueError and "\n" not in msg
    assert str(path) in msg
    for w in words:
        assert w in msg, (w, msg)


def test_friction_file_cli_exit_2(tmp_path):
    import subprocess
    import sys

    from forceobs.io.log import JointLog

    n = 20
    JointLog(np.arange(n) * 1e-3, np.zeros((n, 7)), np.zeros((n, 7)),
             np.zeros((n, 7))).save(tmp_path / "run.npz")
    path = _file(tmp_path, {"Fc": "abc"})
    proc = subprocess.run([sys.executable, "-m", "forceobs", "observe", str(tmp_path / "run.npz"),
                           "--robot", "ulna7", "--friction", str(path), "--out",
                           str(tmp_path / "e.npz")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.count("\n") == 1 and "'abc'" in proc.stderr
    assert not (tmp_path / "e.npz").exists()


def test_friction_file_values_are_read_exactly(tmp_path, ulna7):
    # omitted parameters are 0 (and F0), given ones are kept exactly, identification is ignored
    path = _file(tmp_path, {"Fc": 2.5}, {"velocity_scale": 0.02, "identification": {"x": 1}})
    f = load_friction(path, ulna7)
    assert f.Fc.tolist() == [1.0] * 6 + [2.5]
    assert f.Fv.tolist() == [0.5] * 6 + [0.0]
    assert f.velocity_scale == 0.02 and not f.F0.any()


@pytest.mark.parametrize(("data", "word"), [
    ({"kind": ["x"], "joints": {}}, "kind"),
    ({"kind": "deadband", "deadband": "abc",
      "model": {"kind": "coulomb-viscous", "joints": {"j": {"Fc": 1, "Fv": 1}}}}, "deadband"),
    ({"kind": "deadband", "deadband": {"j": None},
      "model": {"kind": "coulomb-viscous", "joints": {"j": {"Fc": 1, "Fv": 1}}}}, "deadband"),
    ({"kind": "deadband", "deadbnd": 0.1,
      "model": {"kind": "coulomb-viscous", "joints": {"j": {"Fc": 1, "Fv": 1}}}}, "deadbnd"),
])
def test_bad_friction_files_are_one_line_errors(data, word):
    from forceobs.errors import ForceobsError
    from forceobs.friction import friction_from_dict

    with pytest.raises(ForceobsError, match=word):
        friction_from_dict(data, ["j"])
