"""Friction shapes and presets against hand-computed values and the published numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest

import forceobs
from forceobs.friction.law import CoulombViscous
from forceobs.friction.models import GazSigmoid, StribeckFriction, TanhFriction
from forceobs.friction.presets import PRESETS, load_friction

# issue 5 / Gaz et al. RA-L 2019
PHI1 = (0.54615, 0.87224, 0.64068, 1.2794, 0.83904, 0.30301, 0.56489)
PHI2 = (5.1181, 9.0657, 10.136, 5.5903, 8.3469, 17.133, 10.336)
PHI3 = (0.039533, 0.025882, -0.04607, 0.036194, 0.026226, -0.021047, 0.0035526)


def gaz_by_hand(v: float, p1: float, p2: float, p3: float) -> float:
    return p1 / (1 + math.exp(-p2 * (v + p3))) - p1 / (1 + math.exp(-p2 * p3))


def test_presets_are_registered() -> None:
    assert {"ulna7", "panda", "panda-gaz2019", "ur10e"} <= set(PRESETS)
    assert {"tanh", "stribeck", "gaz", "coulomb-viscous"} <= set(forceobs.FrictionModel.registry)


def test_gaz_preset_is_the_published_curve(panda: forceobs.Robot) -> None:
    g = load_friction("panda-gaz2019", panda)
    assert isinstance(g, GazSigmoid)
    np.testing.assert_array_equal(g.phi1, PHI1)
    np.testing.assert_array_equal(g.phi2, PHI2)
    np.testing.assert_array_equal(g.phi3, PHI3)
    for v in (-2.0, -0.3, 0.0, 0.05, 1.0):
        want = [gaz_by_hand(v, *p) for p in zip(PHI1, PHI2, PHI3, strict=True)]
        np.testing.assert_allclose(g.torque(np.full(7, v)), want, rtol=1e-12, atol=1e-15)
    # series shape (N, nv)
    assert g.torque(np.zeros((5, 7))).shape == (5, 7)


def test_tanh_and_stribeck_by_hand() -> None:
    t = TanhFriction(["a", "b"], [2.0, 1.0], [0.5, 0.0], [0.1, 0.2], [0.1, -0.1])
    np.testing.assert_allclose(t.torque(np.array([0.1, -0.4])),
                               [2 * math.tanh(1) + 0.05 + 0.1, -math.tanh(2) - 0.1])
    s = StribeckFriction(["a"], [1.0], [1.5], [0.2], [0.3], [0.0])
    v = 0.1
    np.testing.assert_allclose(s.torque(np.array([v])), [(1 + 0.5 * math.exp(-0.25)) + 0.03])
    np.testing.assert_allclose(s.torque(np.array([-v])), [-(1 + 0.5 * math.exp(-0.25)) - 0.03])
    with pytest.raises(forceobs.InvalidParameter, match="vs"):
        TanhFriction(["a"], [1.0], [0.0], [0.0])


@pytest.mark.parametrize("model", [
    TanhFriction(["joint1", "joint2"], [1.0, 2.0], [0.1, 0.2], [0.01, 0.02], [0.0, 0.3]),
    StribeckFriction(["joint1", "joint2"], [1.0, 2.0], [1.4, 2.5], [0.1, 0.2], [0.3, 0.1],
                     [0.0, 0.0], delta=1.5, velocity_scale=0.001),
    GazSigmoid(["joint1", "joint2"], [0.5, 0.8], [5.0, 9.0], [0.04, -0.02]),
])
def test_json_round_trip_through_load_friction(model, tmp_path, pendulum) -> None:
    names = pendulum.dof_names
    model.joint_names = list(names)
    path = tmp_path / "f.json"
    model.save(path)
    back = load_friction(str(path), pendulum)
    assert type(back) is type(model)
    v = np.array([[0.3, -0.7], [-0.01, 0.02]])
    np.testing.assert_allclose(back.torque(v), model.torque(v), rtol=1e-14)


def test_ur10e_preset_is_the_ur10e_default_and_warns_elsewhere(panda: forceobs.Robot) -> None:
    """Published pi_frcn of UR10E_parameters.txt (Fv, Fc, F0 per joint), on its own robot."""
    f = forceobs.load_robot("ur10e").friction
    np.testing.assert_allclose(f.Fv, [21.256, 20.221, 10.378, 3.575, 2.491, 3.026], atol=6e-4)
    np.testing.assert_allclose(f.Fc, [12.548, 13.266, 4.994, 1.998, 2.690, 2.298], atol=6e-4)
    np.testing.assert_allclose(f.F0, [0.196, -0.754, 0.198, 0.055, -0.010, 0.043], atol=6e-4)
    ur = forceobs.load_robot("ur10")          # CB3 kinematics: not the robot it was fitted on
    assert ur.friction is None
    with pytest.warns(forceobs.ForceobsWarning, match="belongs to robot 'ur10e'"):
        load_friction("ur10e", ur)
    with pytest.raises(forceobs.InvalidParameter, match="shoulder_pan_joint"), \
            pytest.warns(forceobs.ForceobsWarning):
        load_friction("ur10e", panda)


def test_panda_default_is_the_least_squares_fit_of_gaz(panda: forceobs.Robot) -> None:
    f = panda.friction
    assert isinstance(f, CoulombViscous)
    assert (f.Fc > 0).all() and (f.Fv >= 0).all()
    vlim = [2.175] * 4 + [2.61] * 3
    for j in range(7):
        # independent unconstrained LS on the documented grid (bounds are inactive here)
        u = np.linspace(-1, 1, 2001)
        v = np.sign(u) * (0.005 + np.abs(u) * (vlim[j] - 0.005))
        v = v[v != 0]
        y = np.array([gaz_by_hand(x, PHI1[j], PHI2[j], PHI3[j]) for x in v])
        A = np.column_stack([np.sign(v), v, np.ones_like(v)])
        x = np.linalg.lstsq(A, y, rcond=None)[0]
        np.testing.assert_allclose([f.Fc[j], f.Fv[j], f.F0[j]], x, rtol=1e-6, atol=1e-9)
        # the Coulomb level of a sigmoid that saturates at about phi1 / 2
        assert 0.2 * PHI1[j] < f.Fc[j] < 0.75 * PHI1[j]


def test_a_file_identified_on_another_robot_warns(tmp_path) -> None:
    """`forceobs identify` records its robot; the UR10e's identified friction loaded for the
    UR10 (the same joint names, other drives) warns, on its own robot it does not."""
    import json
    import warnings

    ur10e, ur10 = forceobs.load_robot("ur10e"), forceobs.load_robot("ur10")
    data = ur10e.friction.to_dict()
    data["identification"] = {"settings": {"robot": "ur10e"}}
    path = tmp_path / "ur10e_friction.json"
    path.write_text(json.dumps(data))
    with pytest.warns(forceobs.ForceobsWarning, match="identified on robot 'ur10e', not 'ur10'"):
        f = load_friction(str(path), ur10)
    np.testing.assert_allclose(f.Fc, [12.548, 13.266, 4.994, 1.998, 2.690, 2.298], atol=6e-4)
    with warnings.catch_warnings():
        warnings.simplefilter("error", forceobs.ForceobsWarning)
        load_friction(str(path), ur10e)
        load_friction(str(path), ur10, check_robot=False)
