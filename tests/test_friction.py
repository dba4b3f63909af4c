"""Joint friction: the convention tau_f = Fc sign(v) + Fv v (+ F0), files and presets."""

from __future__ import annotations

import json

import numpy as np
import pytest

import forceobs
from forceobs.friction import CoulombViscous, load_friction


def test_coulomb_viscous_by_hand():
    f = CoulombViscous(["a", "b"], [3.0, 1.0], [2.0, 0.5], [0.1, -0.2])
    v = np.array([[0.5, -2.0], [0.0, 1.0]])
    expected = np.array([[3 + 1.0 + 0.1, -1 - 1.0 - 0.2], [0.1, 1 + 0.5 - 0.2]])
    assert np.allclose(f.torque(v), expected)


def test_smooth_sign_is_tanh():
    f = CoulombViscous(["a"], 3.0, 0.0, velocity_scale=0.01)
    assert f.torque(np.array([0.01]))[0] == pytest.approx(3 * np.tanh(1.0))
    assert f.torque(np.array([1.0]))[0] == pytest.approx(3.0, rel=1e-12)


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
