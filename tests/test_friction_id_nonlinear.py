"""Nonlinear friction shapes (CasADi) recovered from simulated logs with known parameters."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from test_friction_id import NOISE, excitation, simulate_free

import forceobs
from forceobs.friction.models import GazSigmoid, StribeckFriction, TanhFriction
from forceobs.identification.friction_id import identify_friction


@pytest.fixture(scope="module")
def gaz_logs(panda):
    truth = forceobs.load_friction("panda-gaz2019", panda)
    traj = excitation(panda)
    return truth, simulate_free(panda, traj, 4.0, truth), \
        simulate_free(panda, traj, 4.0, truth, noise=NOISE, seed=3)


def test_gaz_fit_recovers_the_published_parameters(panda, gaz_logs) -> None:
    truth, clean, _ = gaz_logs
    fit = identify_friction(panda, clean, model="gaz")
    assert isinstance(fit.model, GazSigmoid)
    np.testing.assert_allclose(fit.params["phi1"], truth.phi1, rtol=0.01)
    np.testing.assert_allclose(fit.params["phi2"], truth.phi2, rtol=0.02)
    np.testing.assert_allclose(fit.params["phi3"], truth.phi3, atol=1e-3)
    v = np.linspace(-2, 2, 41)[:, None].repeat(7, 1)
    np.testing.assert_allclose(fit.model.torque(v), truth.torque(v), atol=5e-3)


def test_gaz_fit_with_noise_stays_close(panda, gaz_logs) -> None:
    truth, _, noisy = gaz_logs
    fit = identify_friction(panda, noisy, model="gaz")
    np.testing.assert_allclose(fit.params["phi1"], truth.phi1, rtol=0.03)
    np.testing.assert_allclose(fit.params["phi3"], truth.phi3, atol=6e-3)
    # the friction curve itself (what the observer uses) within 0.02 N m
    v = np.linspace(-2, 2, 41)[:, None].repeat(7, 1)
    np.testing.assert_allclose(fit.model.torque(v), truth.torque(v), atol=0.02)
    inside = (fit.ci_low["phi1"] <= truth.phi1) & (truth.phi1 <= fit.ci_high["phi1"])
    assert inside.sum() >= 5


def test_tanh_fit_on_ulna7(ulna7) -> None:
    names = ulna7.dof_names
    truth = TanhFriction(names, np.full(7, 3.0), np.full(7, 3.0), np.full(7, 0.05))
    log = simulate_free(ulna7, excitation(ulna7), 3.0, truth)
    fit = identify_friction(ulna7, log, model="tanh")
    np.testing.assert_allclose(fit.params["Fc"], 3.0, rtol=0.02)
    np.testing.assert_allclose(fit.params["Fv"], 3.0, rtol=0.02)
    # the smoothing velocity is set by the few samples in the fast transition near reversals
    np.testing.assert_allclose(fit.params["vs"], 0.05, rtol=0.15)


def test_stribeck_fit_on_ulna7(ulna7) -> None:
    names = ulna7.dof_names
    truth = StribeckFriction(names, np.full(7, 3.0), np.full(7, 4.0), np.full(7, 0.2),
                             np.full(7, 3.0), np.zeros(7))
    log = simulate_free(ulna7, excitation(ulna7), 3.0, truth)
    fit = identify_friction(ulna7, log, model="stribeck")
    assert isinstance(fit.model, StribeckFriction)
    np.testing.assert_allclose(fit.params["Fc"], 3.0, rtol=0.01)
    np.testing.assert_allclose(fit.params["Fv"], 3.0, rtol=0.01)
    np.testing.assert_allclose(fit.params["Fs"], 4.0, rtol=0.05)
    np.testing.assert_allclose(fit.params["vs"], 0.2, rtol=0.1)


def test_gaz_with_inertia_on_a_wrong_urdf(panda, gaz_logs) -> None:
    truth, clean, _ = gaz_logs
    wrong = panda.copy()
    for j in range(1, wrong.model.njoints):
        I = wrong.model.inertias[j]
        wrong.model.inertias[j] = pin.Inertia(1.2 * I.mass, I.lever, I.inertia * 1.2)
    wrong.dynamics.invalidate()
    naive = identify_friction(wrong, clean, model="gaz")
    fit = identify_friction(wrong, clean, model="gaz", with_inertia=True)
    assert np.abs(naive.params["phi1"] / truth.phi1 - 1).max() > 0.2
    np.testing.assert_allclose(fit.params["phi1"], truth.phi1, rtol=0.01)
    np.testing.assert_allclose(fit.params["phi3"], truth.phi3, atol=2e-3)
    assert fit.inertia.rank == 48


def test_stribeck_velocity_stays_where_the_data_is() -> None:
    """A joint seen only above 0.05 rad/s whose slowest samples (below 0.052 rad/s) carry 0.5
    N m more (Fc 3, Fv 2): an unbounded Stribeck fit explains them with the far tail of a
    rise below every sample (on the real UR10e excitation Fs = 9e4 N m at vs = 1.3 mrad/s).
    The fitted Stribeck velocity is kept >= the slowest sample, so the torque predicted at
    1 mrad/s stays near the levels the data shows (3 to 3.5 N m), not an unseen 1e4."""
    from forceobs.identification.nonlinear import fit_shape

    rng = np.random.default_rng(4)
    v = rng.uniform(0.05, 1.0, 3000) * rng.choice([-1.0, 1.0], 3000)
    y = (3.0 + 0.5 * (np.abs(v) < 0.052)) * np.sign(v) + 2.0 * v + rng.normal(0.0, 0.05, v.size)
    x, _, _ = fit_shape("stribeck", v, y)
    Fc, Fs, vs, Fv, F0 = x
    assert vs >= np.abs(v).min() * (1 - 1e-6)          # IPOPT keeps bounds to ~1e-8
    law = StribeckFriction(["j"], [Fc], [max(Fs, 0.0)], [vs], [Fv], [F0])
    assert 2.5 < law.torque(np.array([[1e-3]]))[0, 0] < 4.0
