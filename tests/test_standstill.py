"""Standstill: no friction compensation inside a velocity deadband, +-Fc reported per sample.

Ground truth: a log built in the test of an arm held still by static friction of a known value
inside [-Fc, Fc] (a torque the model cannot know), with velocity noise around zero.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import forceobs
from forceobs.friction.law import CoulombViscous, Deadband, friction_from_dict, with_deadband
from forceobs.observers import WrenchEstimator, estimate_residual
from forceobs.observers.uncertainty import force_bound, force_noise_rms, ghost_force

FC = np.array([3.0, 2.5, 2.0, 1.5, 1.0, 0.8, 0.5])


def test_deadband_torque_and_uncertainty():
    base = CoulombViscous(["a", "b"], [3.0, 1.0], [2.0, 0.5], [0.1, -0.2])
    d = Deadband(base, [0.01, 0.001])
    # row 1: a creeps inside its band while b moves: the arm moves, both are compensated;
    # row 2: b creeps while a moves; row 3: both inside their bands: the arm rests
    v = np.array([[0.005, 0.005], [-0.02, -0.0005], [0.002, -0.0005]])
    assert np.allclose(d.torque(v), [[3.0 + 2 * 0.005 + 0.1, 1.0 + 0.5 * 0.005 - 0.2],
                                     [-3.0 - 0.04 + 0.1, -1.0 - 0.5 * 0.0005 - 0.2],
                                     [0.1, -0.2]])
    # a slow joint of a moving arm: Fc + |compensation - F0|; at rest: Fc
    assert np.allclose(d.uncertainty(v), [[3.0 + 3.01, 0.0], [0.0, 1.0 + 1.00025],
                                          [3.0, 1.0]])
    back = friction_from_dict(d.to_dict(), ["a", "b"])
    assert isinstance(back, Deadband) and np.allclose(back.deadband, [0.01, 0.001])
    assert np.allclose(back.torque(v), d.torque(v))
    assert with_deadband(base, 0.0) is base and with_deadband(None, 0.1) is None
    with pytest.raises(forceobs.InvalidParameter, match="deadband"):
        Deadband(base, -1.0)


def test_static_levels_of_the_shapes(panda):
    from forceobs.friction.presets import load_friction

    gaz = load_friction("panda-gaz2019", panda)
    # the Gaz sigmoid saturates at phi1 / 2 on each side of its centre
    assert np.allclose(gaz.static_level(), 0.5 * np.array(
        [0.54615, 0.87224, 0.64068, 1.2794, 0.83904, 0.30301, 0.56489]))


@pytest.fixture(scope="module")
def held(ulna7):
    """ulna7 held still at a pose; the joints' static friction is s * Fc with |s| < 1."""
    rng = np.random.default_rng(7)
    n, dt = 3001, 1e-3
    q0 = ulna7.neutral() + np.array([0.2, 0.5, -0.3, 0.9, 0.2, 0.4, 0.1])
    g = pin.computeGeneralizedGravity(ulna7.model, ulna7.model.createData(), q0)
    # M qdd + C v + g = tau - tau_f at rest: tau = g + tau_static, tau_static slowly varying
    t = np.arange(n) * dt
    s = 0.8 * np.sin(2 * np.pi * 0.5 * t[:, None] + np.arange(7))
    tau = g + s * FC
    v = 3e-4 * rng.standard_normal((n, 7))        # encoder noise around zero
    log = forceobs.JointLog(t, np.tile(q0, (n, 1)), v, tau)
    return log, CoulombViscous(ulna7.dof_names, FC, 0.0)


def test_residual_at_standstill_stays_inside_the_reported_band(ulna7, held):
    log, fr = held
    r_exact = estimate_residual(ulna7, log, gain=100.0, friction=fr)
    r_dead = estimate_residual(ulna7, log, gain=100.0, friction=fr, deadband=2e-3)
    band = Deadband(fr, 2e-3).uncertainty(log.v)
    k = 300                                           # after the start-up (3 / K)
    assert np.all(band[k:] == FC)                     # every sample is inside the deadband
    assert np.all(np.abs(r_dead[k:]) <= band[k:])     # |static friction| < Fc, explained
    # the exact sign flips +-Fc with the noise: low-passed at K that is Fc sqrt(K h / 2) = 0.22 Fc
    # of extra residual noise, on top of the static friction it should show
    extra = np.std(r_exact[k:] - r_dead[k:], axis=0)
    assert np.allclose(extra, FC * np.sqrt(100 * 1e-3 / 2), rtol=0.15)
    est = WrenchEstimator(ulna7, "tool")
    f = est.batch(log.q, r_dead).values
    bound = force_bound(est, log.q, band)
    assert np.all(np.abs(f[k:]) <= bound[k:] + 1e-12)
    assert ghost_force(est.batch(log.q[k:], r_dead[k:])) > 0


def test_force_noise_rms_matches_propagated_samples(ulna7, rng):
    q = np.tile(ulna7.neutral() + 0.3, (1, 1))
    est = WrenchEstimator(ulna7, "tool")
    sigma = np.linspace(0.1, 0.7, 7)
    R = sigma * rng.standard_normal((20000, 7))
    f = est.batch(np.repeat(q, len(R), axis=0), R).values
    assert force_noise_rms(est, q, sigma)[0] == pytest.approx(
        np.sqrt(np.mean(np.sum(f ** 2, axis=1))), rel=0.03)


def test_observe_writes_the_uncertainty(ulna7, held, tmp_path, capsys):
    from forceobs.cli import main

    log, fr = held
    path = log.save(tmp_path / "held.npz")
    fr.save(tmp_path / "fr.json")
    out = tmp_path / "est.csv"
    assert main(["observe", str(path), "--robot", "ulna7", "--friction", str(tmp_path / "fr.json"),
                 "--gain", "100", "--deadband", "auto", "--out", str(out)]) == 0
    assert "standstill: on 100.0% of the samples every joint" in capsys.readouterr().err
    header = out.read_text().splitlines()[1].split(",")
    data = np.loadtxt(out, delimiter=",", skiprows=2)
    band = data[:, header.index("residual_uncertainty_joint1")]
    assert np.allclose(band, FC[0])
    assert "force_uncertainty_fz" in header


def test_a_joint_creeping_while_the_arm_moves_keeps_its_compensation(ulna7):
    """Joint 2 creeps at 2 mrad/s (inside a 3 mrad/s deadband) while joint 1 swings: its
    Coulomb friction is real and compensated; the log is built by inverse dynamics plus the
    friction law written here."""
    n, dt = 4001, 1e-3
    t = np.arange(n) * dt
    q0 = ulna7.neutral() + np.array([0.2, 0.5, -0.3, 0.9, 0.2, 0.4, 0.1])
    q, v, a = (np.tile(q0 * k, (n, 1)) for k in (1.0, 0.0, 0.0))
    q[:, 0] += 0.3 * np.sin(2 * t)
    v[:, 0], a[:, 0] = 0.6 * np.cos(2 * t), -1.2 * np.sin(2 * t)
    q[:, 1] += 0.002 * t
    v[:, 1] = 0.002
    fc, fv = FC, np.full(7, 0.5)
    tau = ulna7.dynamics.rnea_batch(q, v, a) + fc * np.sign(v) + fv * v
    log = forceobs.JointLog(t, q, v, tau)
    fr = CoulombViscous(ulna7.dof_names, fc, fv)
    r = estimate_residual(ulna7, log, gain=50.0, friction=fr, deadband=3e-3,
                          torque_hold="linear")
    k = 300
    moving = np.abs(v[k:, 0]) > 3e-3
    assert moving.mean() > 0.9
    # compensated: only the discretisation and the short rests at joint 1's reversals are
    # left (Fc = 2.5 N m would show on every sample if dropped)
    assert np.percentile(np.abs(r[k:][moving, 1]), 90) < 0.02 * fc[1]


def test_observe_adds_the_model_error_to_the_band(ulna7, held, tmp_path, capsys):
    from forceobs.cli import main

    log, fr = held
    path = log.save(tmp_path / "held.npz")
    fr.save(tmp_path / "fr.json")
    out = tmp_path / "est.npz"
    assert main(["observe", str(path), "--robot", "ulna7", "--friction", str(tmp_path / "fr.json"),
                 "--gain", "100", "--deadband", "0.002", "--model-error", "0.5",
                 "--out", str(out)]) == 0
    band = np.load(out)["residual_uncertainty"]
    assert np.allclose(band, FC + 1.96 * 0.5, rtol=1e-3)         # z(97.5 %) = 1.95996
    assert main(["observe", str(path), "--robot", "ulna7", "--model-error", "-1",
                 "--out", str(tmp_path / "bad.npz")]) == 2
    assert "--model-error" in capsys.readouterr().err and not (tmp_path / "bad.npz").exists()
